<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pregrasp_referee</name>
  <version>0.1.0</version>
  <description>Independent validators of planned paths (joint limits, continuity, collisions with pinocchio + coal, caging during the rotation, upright tolerance during transport): a referee that shares no code with the planner, used by the tests and the experiment runner. No ROS imports.</description>
  <maintainer email="maintainers@pregrasp-planner.dev">Pregrasp planner maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>wam_description</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
