"""Reach: multi-goal RRT-Connect from the current configuration to grasp configurations."""
