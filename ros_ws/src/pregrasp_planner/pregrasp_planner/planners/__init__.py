"""The three motion planners, one subpackage each with its own `config` module:

* `reach/`     - multi-goal RRT-Connect to goal configurations or a grasp region
* `rotation/`  - the caging set from the handle's geometry (`caging`) and the randomized A*
                 over it (`planner`, `steps`)
* `transport/` - the upright-constrained bidirectional RRT to a destination region

`ompl_adapter` is the OMPL glue they share.
"""
