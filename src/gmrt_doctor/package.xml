<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gmrt_doctor</name>
  <version>0.1.0</version>
  <description>The mismatch doctor: locate, explain and model the difference between a simulation and a recording; its bench.</description>
  <maintainer email="servo@gmrt-servo.dev">gmrt-servo developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>gmrt_common</exec_depend>
  <exec_depend>gmrt_plant</exec_depend>
  <exec_depend>gmrt_velocity_loop</exec_depend>
  <exec_depend>gmrt_position_loop</exec_depend>
  <exec_depend>gmrt_lqg</exec_depend>
  <exec_depend>gmrt_sim</exec_depend>
  <exec_depend>gmrt_analysis</exec_depend>
  <exec_depend>gmrt_truth</exec_depend>
  <exec_depend>gmrt_sweep</exec_depend>
  <exec_depend>gmrt_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
