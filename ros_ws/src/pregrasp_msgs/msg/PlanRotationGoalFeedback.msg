# The feedback of one PlanRotation goal, published by its server on /plan_rotation/feedback
# beside the action's own /plan_rotation/_action/feedback: the fields of
# pregrasp_msgs/action/PlanRotation_FeedbackMessage in the same order, the feedback's own
# inlined (the same CDR layout). The action-internal type name is outside the .msg
# grammar that mcap_ros2 parses, so recordings keep the feedback under this type
# (issue 16, item 5). Fields below goal_id: as in action/PlanRotation.action.

unique_identifier_msgs/UUID goal_id   # the goal, as in /plan_rotation/_action/status
int32 expansions
float64 theta_reached_rad     # orientation of the best node so far, rad
string status
