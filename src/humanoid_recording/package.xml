<?xml version="1.0"?>
<package format="3">
  <name>humanoid_recording</name>
  <version>0.1.0</version>
  <description>rosbag2-format MCAP recorder, player and reader.</description>
  <maintainer email="dev@humanoid-acrobatics.invalid">humanoid acrobatics developers</maintainer>
  <license>BSD-3-Clause</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>humanoid_actuators</exec_depend>
  <exec_depend>humanoid_description</exec_depend>
  <!-- the graph's message packages: the recorder and the player import each topic's
       type by name (ros_types.import_message_class) -->
  <exec_depend>humanoid_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-imageio</exec_depend>
  <exec_depend>python3-mujoco-pip</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- pip only, no rosdep key (requirements.txt pins them): mcap, zstandard, lz4, imageio-ffmpeg -->
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
