"""Upright transport: constrained bidirectional RRT (`upright_constraint`) from the grasp to a
goal region at the destination (`goals`), run by `planner`."""
