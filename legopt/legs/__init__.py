"""Where legs come from: parametric templates and real robots from URDF."""
