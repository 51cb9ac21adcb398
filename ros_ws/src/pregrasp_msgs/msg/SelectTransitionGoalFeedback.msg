# The feedback of one SelectTransition goal, published by its server on /select_transition/feedback
# beside the action's own /select_transition/_action/feedback: the fields of
# pregrasp_msgs/action/SelectTransition_FeedbackMessage in the same order, the feedback's own
# inlined (the same CDR layout). The action-internal type name is outside the .msg
# grammar that mcap_ros2 parses, so recordings keep the feedback under this type
# (issue 16, item 5). Fields below goal_id: as in action/SelectTransition.action.

unique_identifier_msgs/UUID goal_id   # the goal, as in /select_transition/_action/status
float64 progress              # 0..1
string status                 # human-readable
