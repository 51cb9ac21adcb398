"""Pre-grasp rotation (the paper's Section III): the caging candidates are generated from the
handle's geometry in `caging_candidates`, tested in `caging_tester`, and the set is built in
`caging` (cached on disk by `caging_cache`); the randomized A* over (configuration, object angle)
states is `planner` + `steps`; their settings are in `config`."""
