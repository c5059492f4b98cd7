cmake_minimum_required(VERSION 3.16)
project(fpr_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/RobotState.msg"
  "msg/DroneState.msg"
  "msg/AttitudeSetpoint.msg"
  "msg/DroneCommand.msg"
  "msg/PassiveReference.msg"
  "msg/ControllerStatus.msg"
  "msg/LinkStatus.msg"
  "msg/PlantLog.msg"
  "msg/ReferenceLog.msg"
  "msg/SetpointProgress.msg"
  "srv/ResetSimulation.srv"
  "srv/VehicleCommand.srv"
  "action/RunMission.action"
  DEPENDENCIES std_msgs geometry_msgs builtin_interfaces action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
