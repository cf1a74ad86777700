cmake_minimum_required(VERSION 3.8)
project(force_control_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ArmTruth.msg"
  "msg/ControllerState.msg"
  "msg/StageTruth.msg"
  "msg/TaskSync.msg"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

# The ROS 2 PyPI wheels (which the Makefile's venv uses instead of a ROS install) export their
# *__rosidl_generator_py targets with the include directories of the manylinux machine that
# built them (/opt/python/cp311-cp311/include/python3.11 and that machine's NumPy headers).
# Those directories do not exist here, so CMake refuses to generate the build of our Python
# type support, which links those targets. Keep the entries that exist and add this
# interpreter's Python and NumPy include directories (found by rosidl_generate_interfaces
# above). On a ROS install from apt every entry exists and this changes nothing.
get_property(_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _imported)
  if(_target MATCHES "__rosidl_generator_py$")
    get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(_dirs)
      set(_existing)
      foreach(_dir IN LISTS _dirs)
        if(EXISTS "${_dir}")
          list(APPEND _existing "${_dir}")
        endif()
      endforeach()
      list(APPEND _existing ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
      list(REMOVE_DUPLICATES _existing)
      set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_existing}")
    endif()
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
