<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wam_sim</name>
  <version>0.1.0</version>
  <description>The simulated world of the pre-grasp planner: a kinematic WAM + BarrettHand simulator node (joint states, trajectory execution, objects caged or fixtured in the hand, scene markers) and the MCAP recorder. The robot and scene models are in wam_description.</description>
  <maintainer email="maintainers@pregrasp-planner.dev">Pregrasp planner maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>pregrasp_msgs</exec_depend>
  <exec_depend>pregrasp_runtime</exec_depend>
  <exec_depend>wam_description</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
