<?xml version="1.0"?>
<package format="3">
  <name>humanoid_description</name>
  <version>0.1.0</version>
  <description>The one robot description (URDF) and loaders for MuJoCo and Pinocchio.</description>
  <maintainer email="dev@humanoid-acrobatics.invalid">humanoid acrobatics developers</maintainer>
  <license>BSD-3-Clause</license>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
