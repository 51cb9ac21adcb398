cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

# Only the message of ROS 2 Jazzy's tf2_msgs (ros2/geometry2): /tf and /tf_static carry it.
# Same package, name and fields as Jazzy's, so the generated type hash (RIHS01) is Jazzy's and
# RViz, Foxglove, tf2_ros and rosbag2 on a full ROS 2 install read our topics and recordings.
# The tf2 services/actions (LookupTransform, TF2Error) are left out: nothing here uses them.
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
