<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>shake_table_studies</name>
  <version>0.1.0</version>
  <description>Campaigns, studies and reports of the NDE lab: the paper's tables and YAML matrices on dask.distributed, robustness, delay and record studies with their figures, the system identification workflow and the HTML report.</description>
  <maintainer email="maintainers@shake-table-lab.org">Shake-table NDE lab maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>metrics</exec_depend>
  <exec_depend>nsbc_controller</exec_depend>
  <exec_depend>numerical_structure</exec_depend>
  <exec_depend>shake_table_experiment</exec_depend>
  <exec_depend>shake_table_launch</exec_depend>
  <exec_depend>shake_table_paper</exec_depend>
  <exec_depend>table_plant</exec_depend>
  <exec_depend>python3-distributed-pip</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-optuna-pip</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
