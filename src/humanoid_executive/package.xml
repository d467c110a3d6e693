<?xml version="1.0"?>
<package format="3">
  <name>humanoid_executive</name>
  <version>0.1.0</version>
  <description>The graph's executive: the contact-phase state machine and the phase manager node.</description>
  <maintainer email="dev@humanoid-acrobatics.invalid">humanoid acrobatics developers</maintainer>
  <license>BSD-3-Clause</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>humanoid_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>humanoid_description</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
