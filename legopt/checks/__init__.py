"""Independent routes to R that share no code with legopt.core.shock: joint space, Pinocchio; random legs for tests."""
