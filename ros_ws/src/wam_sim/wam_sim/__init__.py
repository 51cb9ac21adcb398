"""wam_sim: the simulated world of the pre-grasp planner, the robot and scenes coming from
wam_description:

* `sim_state`, `trajectory_validation` - the ROS-free kinematic simulator and what it accepts
* `sim_node`, `markers` - the ``wam_sim`` node: joint states, objects, markers, trajectory action
* `mcap_recording`, `mcap_reader`, `message_definitions` - MCAP files as rosbag2 writes them
* `recorder_node`, `recorder_config` - the ``recorder`` node: every topic, one file per run
"""
