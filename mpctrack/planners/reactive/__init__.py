"""planners/reactive."""
