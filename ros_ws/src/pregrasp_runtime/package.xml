<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pregrasp_runtime</name>
  <version>0.1.0</version>
  <description>The process loop every node of the pre-grasp planner graph runs in: a MultiThreadedExecutor spun until SIGINT/SIGTERM, a shutdown hook that ends running goals and finalizes files first, and the exit codes (0 clean stop, 2 bad configuration). Used by pregrasp_planner's nodes and by wam_sim, which may not depend on each other.</description>
  <maintainer email="maintainers@pregrasp-planner.dev">Pregrasp planner maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
