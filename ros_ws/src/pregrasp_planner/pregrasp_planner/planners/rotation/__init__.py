"""Pre-grasp rotation (the paper's Section III): the caging set is built in `caging` (cached on
disk by `caging_cache`), the randomized A* over (configuration, object angle) states is
`planner` + `steps`; their settings are in `config`."""
