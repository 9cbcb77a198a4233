<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gmrt_truth</name>
  <version>0.1.0</version>
  <description>Independent truth generator: its own simulation of one GMRT axis (seed equations, own integrator), concealed effects in several physical forms, DAQ-like MCAP recordings for the doctor's bench.</description>
  <maintainer email="servo@gmrt-servo.dev">gmrt-servo developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>gmrt_common</exec_depend>
  <exec_depend>gmrt_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <!-- only the tests use the project's simulator (nominal agreement) and the doctor's bag reader -->
  <test_depend>gmrt_sim</test_depend>
  <test_depend>gmrt_position_loop</test_depend>
  <!-- the tests read the bags back with gmrt_doctor.bagio (the documented contract); not a declared
       dependency: the doctor depends on the truth (its bench), and colcon refuses a cycle -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
