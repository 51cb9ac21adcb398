"""The referee: independent validators of planned paths (no ROS imports).

* `path_validators` - joint limits, continuity, collisions (pinocchio's URDF geometry + coal,
  not the planner's python-fcl checker), caging along the rotation, upright tolerance along the
  transport, and the whole-plan check of a fetch

It shares no code with the planner: it reads the robot and the world from `wam_description`
only, so a planner bug cannot hide in code both sides use (tests/unit/test_import_layers.py
and tests/unit/referee/test_path_validators.py enforce it).
"""
