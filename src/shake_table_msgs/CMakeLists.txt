cmake_minimum_required(VERSION 3.8)
project(shake_table_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TableState.msg"
  "msg/ControllerCommand.msg"
  "msg/StructureDisturbance.msg"
  "msg/ExperimentStatus.msg"
  "msg/Score.msg"
  "msg/RunProgress.msg"
  "msg/StoreyResponse.msg"
  "msg/NodeFault.msg"
  "msg/ExperimentReference.msg"
  "msg/ControllerSignals.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
