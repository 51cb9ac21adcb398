"""Reach: multi-goal RRT-Connect (`planner`) from the current configuration to grasp
configurations, given or sampled in the grasp regions (`goals`); its settings are in `config`."""
