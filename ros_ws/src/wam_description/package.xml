<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wam_description</name>
  <version>0.1.0</version>
  <description>The robot and its world as plain data: the WAM + BarrettHand kinematics, collision primitives and URDF, and the kitchen scene model (furniture, objects, pivots, grasp regions, upright tolerances) with its scene files and loader. No ROS imports.</description>
  <maintainer email="maintainers@pregrasp-planner.dev">Pregrasp planner maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
