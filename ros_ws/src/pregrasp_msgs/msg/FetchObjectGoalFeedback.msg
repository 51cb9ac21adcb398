# The feedback of one FetchObject goal, published by its server on /fetch_object/feedback
# beside the action's own /fetch_object/_action/feedback: the fields of
# pregrasp_msgs/action/FetchObject_FeedbackMessage in the same order, the feedback's own
# inlined (the same CDR layout). The action-internal type name is outside the .msg
# grammar that mcap_ros2 parses, so recordings keep the feedback under this type
# (issue 16, item 5). Fields below goal_id: as in action/FetchObject.action.

unique_identifier_msgs/UUID goal_id   # the goal, as in /fetch_object/_action/status
string stage                  # selection | rotation | reach | grasp | transport | release
float64 progress              # 0..1 over the whole fetch
string message                # human-readable
