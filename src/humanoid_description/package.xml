<?xml version="1.0"?>
<package format="3">
  <name>humanoid_description</name>
  <version>0.1.0</version>
  <description>The one robot description (URDF) and loaders for MuJoCo and Pinocchio.</description>
  <maintainer email="dev@humanoid-acrobatics.invalid">humanoid acrobatics developers</maintainer>
  <license>BSD-3-Clause</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>humanoid_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>python3-mujoco-pip</exec_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
