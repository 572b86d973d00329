<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cell_bag</name>
  <version>0.1.0</version>
  <description>rosbag2-compatible bags with MCAP storage: writer, reader, recover, info, filter, the recorder and player nodes and the cell bag verbs.</description>
  <maintainer email="cell@example.org">Countersinking cell maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rosbag2_interfaces</exec_depend>
  <exec_depend>cell_common</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- mcap has no rosdep key: it comes from pip (requirements.in). -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-numpy</test_depend>
  <test_depend>std_msgs</test_depend>
  <test_depend>cell_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
