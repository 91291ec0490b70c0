cmake_minimum_required(VERSION 3.8)
project(quad_msgs)

find_package(ament_cmake REQUIRED)
# Contained work-around for the ROS 2 PyPI wheels (no effect on a regular ROS install):
# see cmake/pypi_wheel_fixups.cmake for why.
include(cmake/pypi_wheel_fixups.cmake)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)


rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/QuadState.msg"
  "msg/Measurement.msg"
  "msg/ControlInput.msg"
  "msg/ReferenceTrajectory.msg"
  "msg/MpcStatus.msg"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

# rosidl_generate_interfaces() finds more packages (generators and their deps): fix them all.
quad_msgs_fix_wheel_exports()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
