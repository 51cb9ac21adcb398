<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ros2cli_lite</name>
  <version>0.1.0</version>
  <description>A stand-in for the ros2cli verbs (topic, action, bag info/play) that the PyPI ROS 2 wheels lack, with ros2cli's syntax and output; on a full ROS 2 install scripts/bin/ros2 runs the real ros2cli instead.</description>
  <maintainer email="maintainers@pregrasp-planner.dev">Pregrasp planner maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>wam_sim</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
