<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>force_control_bags</name>
  <version>0.1.0</version>
  <description>The force controller's recordings: the bag_recorder node (rosbag2 MCAP bags), the bag reader and writer, the analysis and plots of recorded runs, and the force_bag tool.</description>
  <maintainer email="maintainers@force-control.invalid">force_control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>force_control</exec_depend>
  <exec_depend>force_control_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- rosdistro has no key for the mcap library alone: this pip key installs it (and its codecs) -->
  <exec_depend>mcap-ros2-support</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
