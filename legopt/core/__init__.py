"""The physics: spatial algebra, the leg model and the shock recursion (eqs. 5, 12-26).  Imports numpy and casadi only."""
