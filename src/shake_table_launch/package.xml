<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>shake_table_launch</name>
  <version>0.1.0</version>
  <description>The graph launch of the NDE lab: a case to the nodes' parameters, the nodes started grouped, composed or one per process, the supervisor's bounded waits, the run summary and exit statuses from the bag, the parameter reference.</description>
  <maintainer email="maintainers@shake-table-lab.org">Shake-table NDE lab maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>metrics</exec_depend>
  <exec_depend>nsbc_controller</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>shake_table_experiment</exec_depend>
  <exec_depend>shake_table_graph</exec_depend>
  <exec_depend>shake_table_msgs</exec_depend>
  <exec_depend>table_plant</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
