<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>table_plant</name>
  <version>0.1.0</version>
  <description>Shake table plant for the NDE: equivalent closed-loop, inner-loop and mounted-structure table models (pure numpy/scipy) and the table_plant node that owns the 1 kHz clock.</description>
  <maintainer email="maintainers@shake-table-lab.org">Shake-table NDE lab maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- the compiled kernels include these packages' headers -->
  <build_depend>discrete_time</build_depend>
  <build_depend>numerical_structure</build_depend>
  <exec_depend>discrete_time</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>numerical_structure</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>shake_table_graph</exec_depend>
  <exec_depend>shake_table_msgs</exec_depend>
  <exec_depend>shake_table_paper</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
