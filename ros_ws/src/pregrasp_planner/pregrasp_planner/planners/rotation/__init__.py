"""Pre-grasp rotation (the paper's Section III): the caging set is built in `caging`, the
randomized A* over (configuration, object angle) states is `planner` + `steps`."""
