"""legopt: design robot legs that transmit the least landing shock to the torso.

Implements R = Q A B of Singh & Featherstone, "Mechanical shock propagation reduction in robot legs",
IEEE RA-L 5(2), 2020, for numbers and CasADi symbols alike.
"""
__version__ = "0.1.0"
