"""The referee: independent validators of planned paths (no ROS imports).

* `path_validators` - the checks of a path: joint limits, continuity, collisions, caging along
  the rotation, upright tolerance along the transport, and a whole plan given as arrays
* `fetch_plan`      - the whole-plan check of a planned fetch (the planner's FetchPlan)
* `collision_world` - pinocchio's geometry of the robot from the URDF + coal shapes of the scene
  (not the planner's python-fcl checker)
* `cage_test`       - is a handle inside the cage of the hand's palm and curled fingers
* `held_clearance`  - how close the carried object comes to the world (python-fcl distances)
* `sampling`        - samples along a path and how the validators name them

It shares no code with the planner: it reads the robot and the world from `wam_description`
only, so a planner bug cannot hide in code both sides use (tests/unit/test_import_layers.py
and tests/unit/referee/test_path_validators.py enforce it).
"""
