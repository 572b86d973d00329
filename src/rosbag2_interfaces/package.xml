<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rosbag2_interfaces</name>
  <version>0.26.0</version>
  <description>Stand-in for rosbag2 Jazzy's rosbag2_interfaces: only the player-control services
    (pause, resume, toggle_paused, is_paused, get_rate, set_rate) that `cell bag play` serves, with
    the same names and fields. rosbag2 is not installable here; with a full ROS 2 install, skip this
    package (colcon build --packages-skip rosbag2_interfaces) and the real one is used.</description>
  <maintainer email="cell@example.org">Countersinking cell maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
