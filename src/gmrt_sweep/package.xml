<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gmrt_sweep</name>
  <version>0.1.0</version>
  <description>Sweep engine: many seeded runs on Dask distributed (LocalCluster by default) or serially, streamed to Parquet, resumable.</description>
  <maintainer email="servo@gmrt-servo.dev">gmrt-servo developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>gmrt_common</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
