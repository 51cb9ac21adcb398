<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pregrasp_planner</name>
  <version>0.1.0</version>
  <description>Pre-grasp rotation planning for transport tasks (Chang, Srinivasa, Pollard, ICRA 2010): a plain-Python planning library and thin ROS 2 action-server nodes.</description>
  <maintainer email="maintainers@pregrasp-planner.dev">Pregrasp planner maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>pregrasp_msgs</exec_depend>
  <exec_depend>pregrasp_runtime</exec_depend>
  <exec_depend>wam_description</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
