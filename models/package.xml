<?xml version="1.0"?>
<package format="2">
  <!-- Lets model files refer to each other as package://drake_grasp/... -->
  <name>drake_grasp</name>
  <version>0.1.0</version>
  <description>Models of the simulated Calandra et al. (2017) rig: Sawyer, WSG-50 with GelSight pads, table.</description>
  <maintainer email="drake_grasp@example.invalid">drake_grasp developers</maintainer>
  <license>BSD-3-Clause</license>
</package>
