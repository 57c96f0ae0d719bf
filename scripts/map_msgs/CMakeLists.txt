# map_msgs interface package, built by scripts/env.sh where no ROS 2 Jazzy with map_msgs is
# installed (the pip wheels of ROS 2 ship no map_msgs). The interfaces of Jazzy's map_msgs
# (ros-planning/navigation_msgs 2.4), field for field; no linters, no tests.
cmake_minimum_required(VERSION 3.8)
project(map_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(nav_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/OccupancyGridUpdate.msg"
  "msg/PointCloud2Update.msg"
  "msg/ProjectedMapInfo.msg"
  "msg/ProjectedMap.msg"
  "srv/GetMapROI.srv"
  "srv/GetPointMapROI.srv"
  "srv/GetPointMap.srv"
  "srv/ProjectedMapsInfo.srv"
  "srv/SaveMap.srv"
  "srv/SetMapProjections.srv"
  DEPENDENCIES nav_msgs sensor_msgs std_msgs
)

include("${CMAKE_CURRENT_LIST_DIR}/../wheel_includes.cmake")

ament_export_dependencies(rosidl_default_runtime)
ament_package()
