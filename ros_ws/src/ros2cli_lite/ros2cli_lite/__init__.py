"""Stand-ins for the ROS 2 command-line tools this project's users need.

PyPI carries rclpy but not ros2cli, rosbag2 or rosidl_runtime_py, so this package provides
the parts of them a user of the pre-grasp planner reaches for, with the syntax and output
format of ROS 2 Jazzy:

* `msg_types`   - import message/service/action classes from ``pkg/msg/Type`` style names
* `msg_yaml`    - message <-> YAML/dict conversion as in ``rosidl_runtime_py``
* `bag_info`    - the ``ros2 bag info`` summary (recordings are read by `wam_sim.mcap_reader`)
* `replay`      - republish a recording (``scripts/replay``, ``ros2 bag play``)
* `topic_verbs` / `action_verbs` - ``ros2 topic ...`` and ``ros2 action ...``
* `ros2_cli`    - the ``ros2`` argparse dispatch (``scripts/bin/ros2``)

On a full ROS 2 install ``scripts/bin/ros2`` runs the real ros2cli instead.
"""
