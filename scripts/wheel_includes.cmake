# Included by the interface packages that scripts/env.sh builds (scripts/tf2_msgs, scripts/map_msgs)
# after rosidl_generate_interfaces.
#
# The ROS 2 wheels' CMake export files name the include directories of the Python (and numpy)
# that built the wheels, e.g. /opt/python/cp311-cp311/include/python3.11, which do not exist
# here. Point every such missing directory of an imported target at this build's Python.
execute_process(
  COMMAND "${Python3_EXECUTABLE}" -c "import numpy; print(numpy.get_include())"
  OUTPUT_VARIABLE _wheel_numpy_include
  OUTPUT_STRIP_TRAILING_WHITESPACE
  RESULT_VARIABLE _wheel_numpy_result)
if(NOT _wheel_numpy_result EQUAL 0)
  message(FATAL_ERROR "numpy is not importable by ${Python3_EXECUTABLE}")
endif()
get_property(_wheel_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _wheel_imported)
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
      list(APPEND _fixed "${_wheel_numpy_include}")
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
