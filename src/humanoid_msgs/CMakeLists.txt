cmake_minimum_required(VERSION 3.21)
project(humanoid_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(action_msgs REQUIRED)
find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/JointCommand.msg"
  "msg/RobotState.msg"
  "msg/ActuatorState.msg"
  "msg/PlanKnot.msg"
  "msg/PlanStats.msg"
  "msg/MotionPlan.msg"
  "msg/MpcSolution.msg"
  "msg/ControlPhase.msg"
  "msg/PlanAck.msg"
  "srv/PlanMotion.srv"
  "srv/ResetSim.srv"
  "srv/ApplyPush.srv"
  "action/ExecuteMotion.action"
  DEPENDENCIES std_msgs geometry_msgs builtin_interfaces action_msgs
)

# The ROS 2 wheels from PyPI were built in a manylinux container: their exported CMake
# targets name that machine's Python and NumPy include directories. Rewrite every imported
# target's include path to this machine's, so the Python typesupport compiles. Must run after
# rosidl_generate_interfaces, which imports more targets.
set(_build_python_include "/opt/python/cp311-cp311/include/python3.11")
get_directory_property(_imported_targets IMPORTED_TARGETS)
foreach(_target IN LISTS _imported_targets)
  get_target_property(_includes ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(NOT _includes)
    continue()
  endif()
  set(_fixed "")
  foreach(_dir IN LISTS _includes)
    if(_dir MATCHES "^/opt/python/.*/numpy/")
      list(APPEND _fixed ${Python3_NumPy_INCLUDE_DIRS})
    elseif(_dir MATCHES "^/opt/python/")
      list(APPEND _fixed ${Python3_INCLUDE_DIRS})
    else()
      list(APPEND _fixed ${_dir})
    endif()
  endforeach()
  list(REMOVE_DUPLICATES _fixed)
  set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
