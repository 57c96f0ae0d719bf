# tf2_msgs interface package, built by scripts/build_tf2_msgs.sh where no ROS 2 Jazzy with
# tf2_msgs is installed (the pip wheels of ROS 2 ship no tf2_msgs). Same interfaces, same type
# hashes as Jazzy's tf2_msgs; no linters, no tests.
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

# The ROS 2 wheels' CMake export files name the include directories of the Python (and numpy)
# that built the wheels, e.g. /opt/python/cp311-cp311/include/python3.11, which do not exist
# here. Point every such missing directory of an imported target at this build's Python.
execute_process(
  COMMAND "${Python3_EXECUTABLE}" -c "import numpy; print(numpy.get_include())"
  OUTPUT_VARIABLE _tf2_msgs_numpy_include
  OUTPUT_STRIP_TRAILING_WHITESPACE
  RESULT_VARIABLE _tf2_msgs_numpy_result)
if(NOT _tf2_msgs_numpy_result EQUAL 0)
  message(FATAL_ERROR "numpy is not importable by ${Python3_EXECUTABLE}")
endif()
get_property(_tf2_msgs_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _tf2_msgs_imported)
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(NOT _dirs)
    continue()
  endif()
  set(_fixed)
  set(_changed FALSE)
  foreach(_dir IN LISTS _dirs)
    if(NOT EXISTS "${_dir}" AND _dir MATCHES "/include/python3\\.[0-9]+$")
      list(APPEND _fixed ${Python3_INCLUDE_DIRS})
      set(_changed TRUE)
    elseif(NOT EXISTS "${_dir}" AND _dir MATCHES "/numpy/(_core/)?include$")
      list(APPEND _fixed "${_tf2_msgs_numpy_include}")
      set(_changed TRUE)
    else()
      list(APPEND _fixed "${_dir}")
    endif()
  endforeach()
  if(_changed)
    list(REMOVE_DUPLICATES _fixed)
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
