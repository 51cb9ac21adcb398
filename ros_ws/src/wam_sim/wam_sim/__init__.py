"""wam_sim: the simulated world of the pre-grasp planner (robot model, scenes, simulator, recorder)."""
