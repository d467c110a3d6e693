<?xml version="1.0"?>
<package format="3">
  <name>humanoid_sim</name>
  <version>0.1.0</version>
  <description>MuJoCo simulator node with the actuator/battery model at every physics step.</description>
  <maintainer email="dev@humanoid-acrobatics.invalid">humanoid acrobatics developers</maintainer>
  <license>BSD-3-Clause</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>humanoid_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>humanoid_actuators</exec_depend>
  <exec_depend>humanoid_description</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-mujoco-pip</exec_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
