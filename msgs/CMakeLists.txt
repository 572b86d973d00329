cmake_minimum_required(VERSION 3.16)
project(cell_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(action_msgs REQUIRED)

set(interface_files
  "action/Capture.action"
  "action/Clamp.action"
  "action/Countersink.action"
  "action/Inspect.action"
  "action/MoveToHole.action"
  "action/SetPivot.action"
  "msg/CellState.msg"
  "msg/ClockHold.msg"
  "msg/CountersinkMeasurement.msg"
  "msg/CutFeatures.msg"
  "msg/CutOutcome.msg"
  "msg/GprStatus.msg"
  "msg/HoleRecord.msg"
  "msg/HoleTruth.msg"
  "msg/RobotStatus.msg"
  "msg/SensorBlock.msg"
  "msg/SimCutPhysics.msg"
  "srv/GprInfo.srv"
  "srv/GprPredict.srv"
  "srv/GprReset.srv"
  "srv/GprTrain.srv"
  "srv/StartCampaign.srv"
)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${interface_files}
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs sensor_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
