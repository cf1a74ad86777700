<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>force_control_msgs</name>
  <version>0.1.0</version>
  <description>Interfaces of force_control: ControllerState, the outer force controller's per-cycle state (reference, force, error, command, compliance estimate, mode, flags, safe-stop reason); ArmTruth and StageTruth, the simulators' ground truth; TaskSync, a task node's word to the controller under sim time.</description>
  <maintainer email="maintainers@force-control.invalid">force_control maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <build_depend>rosidl_default_generators</build_depend>
  <depend>builtin_interfaces</depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
