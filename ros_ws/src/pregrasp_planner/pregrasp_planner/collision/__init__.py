"""Collision checking for the planners.

* `checker`      - `CollisionChecker`, the one facade every planner uses (arm, hand and held
  object against the world and themselves; the C++ hot path)
* `model`        - what is checked against what (self-collision groups, held-object pairs)
* `held`         - the object fixtured in the hand at a grasp (`held_object`)
* `arm_geometry` - the pinocchio/coal model behind the C++ check
* `fcl_backend`  - the python-fcl queries (clearances, pair names, the reference check)
* `dense_check`  - densely sampled path segments with refinement near obstacles
"""
