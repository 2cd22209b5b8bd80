<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>shake_table_bringup</name>
  <version>0.1.0</version>
  <description>Bring-up of the NDE lab: the shake-table command (its parser and handlers) and the parameter files.</description>
  <maintainer email="maintainers@shake-table-lab.org">Shake-table NDE lab maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ground_motion</exec_depend>
  <exec_depend>metrics</exec_depend>
  <exec_depend>nsbc_controller</exec_depend>
  <exec_depend>numerical_structure</exec_depend>
  <exec_depend>shake_table_experiment</exec_depend>
  <exec_depend>shake_table_graph</exec_depend>
  <exec_depend>shake_table_launch</exec_depend>
  <exec_depend>shake_table_paper</exec_depend>
  <exec_depend>shake_table_studies</exec_depend>
  <exec_depend>table_plant</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
