<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gmrt_study</name>
  <version>0.1.0</version>
  <description>Studies on the simulated axis: pointing in wind for the three controllers over a fleet of antennas (gmrt study wind).</description>
  <maintainer email="servo@gmrt-servo.dev">gmrt-servo developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>gmrt_common</exec_depend>
  <exec_depend>gmrt_plant</exec_depend>
  <exec_depend>gmrt_velocity_loop</exec_depend>
  <exec_depend>gmrt_position_loop</exec_depend>
  <exec_depend>gmrt_lqg</exec_depend>
  <exec_depend>gmrt_sim</exec_depend>
  <exec_depend>gmrt_sweep</exec_depend>
  <exec_depend>gmrt_analysis</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
