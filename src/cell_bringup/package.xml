<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cell_bringup</name>
  <version>0.1.0</version>
  <description>Graph configs and parameter files, the launcher, the graph probe and the graph test harness, and the node and launch verbs of the cell command.</description>
  <maintainer email="cell@example.org">Countersinking cell maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>cell_common</exec_depend>
  <!-- the packages whose nodes its graph configs start -->
  <exec_depend>cell_bag</exec_depend>
  <exec_depend>cell_sim</exec_depend>
  <exec_depend>inspection</exec_depend>
  <exec_depend>gpr_service</exec_depend>
  <exec_depend>orchestrator</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
