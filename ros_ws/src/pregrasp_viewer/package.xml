<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pregrasp_viewer</name>
  <version>0.1.0</version>
  <description>A 3D view of a fetch in the browser (viser, URDF via yourdfpy): the robot from /robot_description, the scene and objects from /scene_markers, every stage's planned trajectory, the rotation's object path, the transport path coloured by its payload cost c(q), and the selection's s(theta) as a polar plot; live from the graph (rclpy, live.py only) or replayed from an MCAP recording with a timeline.</description>
  <maintainer email="maintainers@pregrasp-planner.dev">Pregrasp planner maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>wam_description</exec_depend>
  <exec_depend>pregrasp_planner</exec_depend>
  <exec_depend>pregrasp_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
