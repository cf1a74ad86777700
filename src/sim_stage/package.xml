<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sim_stage</name>
  <version>0.1.0</version>
  <description>The bench for force_control: a simulated 1 kHz velocity-servoed axis with a force sensor calibrated to the JHU stage of Roy and Whitcomb (2002), the offline simulator, calibration, experiments, the supervisor and force_graph.</description>
  <maintainer email="maintainers@force-control.invalid">force_control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>force_control</exec_depend>
  <exec_depend>force_control_bags</exec_depend>
  <exec_depend>force_control_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- the launch file -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- the simulated arm: MuJoCo from pip (rosdistro has only a pip key for it) -->
  <exec_depend>python3-mujoco-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
