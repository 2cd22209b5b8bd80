<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>nsbc_controller</name>
  <version>0.1.0</version>
  <description>NSBC and IBC shake-table controllers (paper Eq. 13-15): linear model, feed-forward, nonlinear-signal feedback, ground-motion records (pure numpy/scipy) and the nsbc_controller node.</description>
  <maintainer email="maintainers@shake-table-lab.org">Shake-table NDE lab maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- the compiled kernels include these packages' headers -->
  <build_depend>discrete_time</build_depend>
  <exec_depend>ground_motion</exec_depend>
  <exec_depend>discrete_time</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>shake_table_graph</exec_depend>
  <exec_depend>shake_table_msgs</exec_depend>
  <exec_depend>shake_table_paper</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
