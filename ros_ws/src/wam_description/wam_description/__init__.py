"""The robot and the world it plans in, as plain data (no ROS imports):

* `models` - the WAM + BarrettHand: kinematic parameters, collision primitives, URDF builder
* `scene`  - furniture, pivoting objects, grasp and destination regions, tolerances, and the
  loader of the scene files in `scenes/`
* `error_codes` - `ErrorCode`, the plain-Python mirror of ``pregrasp_msgs/msg/ErrorCode``
* `joint_names` - the one duplicate-name check of joint lists in messages

Both the planner (`pregrasp_planner`) and the simulator (`wam_sim`) depend on this package;
it depends on neither (tests/unit/test_import_layers.py enforces the direction).
"""
