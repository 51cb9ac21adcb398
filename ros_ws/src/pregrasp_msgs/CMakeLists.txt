cmake_minimum_required(VERSION 3.8)
project(pregrasp_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(action_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(std_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)
find_package(unique_identifier_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ErrorCode.msg"
  "msg/JointConfiguration.msg"
  "msg/TransitionCandidate.msg"
  "msg/StageTiming.msg"
  "msg/StageResult.msg"
  "msg/FetchRecord.msg"
  "msg/ObjectState.msg"
  "msg/ObjectStates.msg"
  "msg/ExecuteTrajectoryGoalFeedback.msg"
  "msg/SelectTransitionGoalFeedback.msg"
  "msg/PlanRotationGoalFeedback.msg"
  "msg/PlanReachGoalFeedback.msg"
  "msg/PlanTransportGoalFeedback.msg"
  "msg/FetchObjectGoalFeedback.msg"
  "action/ExecuteTrajectory.action"
  "action/SelectTransition.action"
  "action/PlanRotation.action"
  "action/PlanReach.action"
  "action/PlanTransport.action"
  "action/FetchObject.action"
  "srv/StartRecording.srv"
  "srv/StopRecording.srv"
  DEPENDENCIES action_msgs builtin_interfaces geometry_msgs sensor_msgs std_msgs trajectory_msgs
    unique_identifier_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
