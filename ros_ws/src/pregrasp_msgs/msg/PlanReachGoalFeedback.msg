# The feedback of one PlanReach goal, published by its server on /plan_reach/feedback
# beside the action's own /plan_reach/_action/feedback: the fields of
# pregrasp_msgs/action/PlanReach_FeedbackMessage in the same order, the feedback's own
# inlined (the same CDR layout). The action-internal type name is outside the .msg
# grammar that mcap_ros2 parses, so recordings keep the feedback under this type
# (issue 16, item 5). Fields below goal_id: as in action/PlanReach.action.

unique_identifier_msgs/UUID goal_id   # the goal, as in /plan_reach/_action/status
float64 elapsed_s
string status
