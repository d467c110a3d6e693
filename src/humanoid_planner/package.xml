<?xml version="1.0"?>
<package format="3">
  <name>humanoid_planner</name>
  <version>0.1.0</version>
  <description>AAKD and KD kino-dynamic planners and the plan_motion service.</description>
  <maintainer email="dev@humanoid-acrobatics.invalid">humanoid acrobatics developers</maintainer>
  <license>BSD-3-Clause</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>humanoid_msgs</exec_depend>
  <exec_depend>humanoid_actuators</exec_depend>
  <exec_depend>humanoid_description</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>casadi-pip</exec_depend>
  <!-- pip only, no rosdep key (requirements.txt pins them): adam-robotics -->
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
