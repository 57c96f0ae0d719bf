<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>map_msgs</name>
  <version>2.4.0</version>
  <description>
    The map_msgs interfaces of ROS 2 Jazzy (OccupancyGridUpdate, PointCloud2Update, ProjectedMap,
    ProjectedMapInfo and their services), built locally by occgrid_ism's bootstrap where no
    map_msgs is installed.
  </description>
  <maintainer email="maintainers@occgrid-ism.dev">occgrid_ism maintainers</maintainer>
  <license>BSD</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>nav_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>std_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
