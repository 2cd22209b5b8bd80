<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>discrete_time</name>
  <version>0.1.0</version>
  <description>Discrete-time design the cores share at run time, on numpy alone: the zero-order hold, transfer function and state-space conversions, Butterworth filters, polyphase resampling.</description>
  <maintainer email="maintainers@shake-table-lab.org">Shake-table NDE lab maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-scipy</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
