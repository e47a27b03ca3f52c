"""planners/mpc."""
