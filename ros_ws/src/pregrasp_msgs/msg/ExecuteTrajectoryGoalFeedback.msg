# The feedback of one ExecuteTrajectory goal, published by its server on /wam/execute_trajectory/feedback
# beside the action's own /wam/execute_trajectory/_action/feedback: the fields of
# pregrasp_msgs/action/ExecuteTrajectory_FeedbackMessage in the same order, the feedback's own
# inlined (the same CDR layout). The action-internal type name is outside the .msg
# grammar that mcap_ros2 parses, so recordings keep the feedback under this type
# (issue 16, item 5). Fields below goal_id: as in action/ExecuteTrajectory.action.

unique_identifier_msgs/UUID goal_id   # the goal, as in /wam/execute_trajectory/_action/status
trajectory_msgs/JointTrajectoryPoint desired  # commanded point now
trajectory_msgs/JointTrajectoryPoint actual   # simulated point now
float64 fraction_done         # 0..1 of the trajectory duration
