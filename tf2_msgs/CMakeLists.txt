cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

# Built only where no tf2_msgs is installed (scripts/bootstrap.sh): the message upstream's
# ros2/geometry2 tf2_msgs (Jazzy) generates, with the same name and definition, hence the same
# type hash. Its action, service and TF2Error are left out: quad_mpc uses none of them.
find_package(ament_cmake REQUIRED)
# The PyPI-wheel work-around quad_msgs uses (no effect on a regular ROS install).
include(${CMAKE_CURRENT_SOURCE_DIR}/../quad_msgs/cmake/pypi_wheel_fixups.cmake)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES builtin_interfaces geometry_msgs
)

quad_msgs_fix_wheel_exports()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
