# tf2_msgs interface package, built by scripts/env.sh where no ROS 2 Jazzy with tf2_msgs is
# installed (the pip wheels of ROS 2 ship no tf2_msgs). Same interfaces, same type hashes as
# Jazzy's tf2_msgs; no linters, no tests.
cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TF2Error.msg"
  "msg/TFMessage.msg"
  "srv/FrameGraph.srv"
  "action/LookupTransform.action"
  DEPENDENCIES builtin_interfaces geometry_msgs
)

include("${CMAKE_CURRENT_LIST_DIR}/../wheel_includes.cmake")

ament_export_dependencies(rosidl_default_runtime)
ament_package()
