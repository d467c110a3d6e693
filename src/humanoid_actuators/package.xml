<?xml version="1.0"?>
<package format="3">
  <name>humanoid_actuators</name>
  <version>0.1.0</version>
  <description>Motor, gear and battery model of the MIT Humanoid, eq. (1)-(5): a plain library.</description>
  <maintainer email="dev@humanoid-acrobatics.invalid">humanoid acrobatics developers</maintainer>
  <license>BSD-3-Clause</license>
  <!-- the C plugin is compiled against numpy's headers -->
  <build_depend>python3-numpy</build_depend>
  <exec_depend>humanoid_description</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
