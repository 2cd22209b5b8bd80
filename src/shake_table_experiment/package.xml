<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>shake_table_experiment</name>
  <version>0.1.0</version>
  <description>The experiment of the NDE lab: the case (what one run is), its pre-flight, the offline simulation with its compiled step loop, the run and campaign directories, the ROS domain lock and the printed summaries.</description>
  <maintainer email="maintainers@shake-table-lab.org">Shake-table NDE lab maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- the compiled kernels include these packages' headers -->
  <build_depend>discrete_time</build_depend>
  <build_depend>numerical_structure</build_depend>
  <build_depend>nsbc_controller</build_depend>
  <build_depend>table_plant</build_depend>
  <exec_depend>ground_motion</exec_depend>
  <exec_depend>metrics</exec_depend>
  <exec_depend>nsbc_controller</exec_depend>
  <exec_depend>numerical_structure</exec_depend>
  <exec_depend>shake_table_paper</exec_depend>
  <exec_depend>table_plant</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
