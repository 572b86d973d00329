<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cell_campaign</name>
  <version>0.1.0</version>
  <description>The campaign on the brought-up cell (cell run), its run records and report, the offline studies (cell redecide), and the cell command that assembles every package's verbs.</description>
  <maintainer email="cell@example.org">Countersinking cell maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>std_srvs</exec_depend>
  <exec_depend>cell_msgs</exec_depend>
  <exec_depend>cell_common</exec_depend>
  <exec_depend>cell_bag</exec_depend>
  <exec_depend>cell_view</exec_depend>
  <exec_depend>cell_bringup</exec_depend>
  <exec_depend>cell_sim</exec_depend>
  <exec_depend>inspection</exec_depend>
  <exec_depend>gpr_service</exec_depend>
  <exec_depend>orchestrator</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>rclpy</test_depend>
  <test_depend>diagnostic_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
