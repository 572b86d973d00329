cmake_minimum_required(VERSION 3.16)
project(rosbag2_interfaces)

# The player-control services of rosbag2 Jazzy's rosbag2_interfaces, with the same names and
# fields (so the same type hashes), for `cell bag play` where rosbag2 is not installable.
# With a full ROS 2 install, skip this package and use the real one (README.md).
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "srv/GetRate.srv"
  "srv/IsPaused.srv"
  "srv/Pause.srv"
  "srv/Resume.srv"
  "srv/SetRate.srv"
  "srv/TogglePaused.srv"
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
