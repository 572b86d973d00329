<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cell_view</name>
  <version>0.1.0</version>
  <description>The running cell in Foxglove: the live_view node (Foxglove WebSocket), the cell's frames and 3D scene, and a Foxglove layout.</description>
  <maintainer email="cell@example.org">Countersinking cell maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>cell_msgs</exec_depend>
  <exec_depend>cell_common</exec_depend>
  <exec_depend>cell_sim</exec_depend>
  <exec_depend>cell_bag</exec_depend>
  <!-- foxglove-sdk has no rosdep key: it comes from pip (requirements.in). -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>ament_index_python</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
