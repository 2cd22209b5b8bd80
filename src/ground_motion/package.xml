<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ground_motion</name>
  <version>0.1.0</version>
  <description>The experiment's reference: ground-motion records read, converted, resampled, scaled and windowed, the same for every controller, the scorer, the recorder and the offline simulation.</description>
  <maintainer email="maintainers@shake-table-lab.org">Shake-table NDE lab maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>discrete_time</exec_depend>
  <exec_depend>shake_table_graph</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
