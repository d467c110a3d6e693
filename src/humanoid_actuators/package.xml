<?xml version="1.0"?>
<package format="3">
  <name>humanoid_actuators</name>
  <version>0.1.0</version>
  <description>Motor, gear and battery model of the MIT Humanoid, eq. (1)-(5): a plain library.</description>
  <maintainer email="dev@humanoid-acrobatics.invalid">humanoid acrobatics developers</maintainer>
  <license>BSD-3-Clause</license>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
