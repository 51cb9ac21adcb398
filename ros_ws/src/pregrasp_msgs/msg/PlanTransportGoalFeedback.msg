# The feedback of one PlanTransport goal, published by its server on /plan_transport/feedback
# beside the action's own /plan_transport/_action/feedback: the fields of
# pregrasp_msgs/action/PlanTransport_FeedbackMessage in the same order, the feedback's own
# inlined (the same CDR layout). The action-internal type name is outside the .msg
# grammar that mcap_ros2 parses, so recordings keep the feedback under this type
# (issue 16, item 5). Fields below goal_id: as in action/PlanTransport.action.

unique_identifier_msgs/UUID goal_id   # the goal, as in /plan_transport/_action/status
float64 elapsed_s
string status
