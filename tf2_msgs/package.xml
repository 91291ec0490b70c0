<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <!-- The message subset of ros2/geometry2's tf2_msgs (Jazzy 0.36.4) that quad_mpc publishes,
       with upstream's package name, version and message definition unchanged, so the type is
       the same as on a full ROS install (test/packaging/test_tf2_msgs.py checks name, fields
       and type hash). scripts/bootstrap.sh builds it only where no tf2_msgs is installed;
       a full ROS install's package is used instead. -->
  <name>tf2_msgs</name>
  <version>0.36.4</version>
  <description>
    tf2_msgs (TFMessage only), built in the quad_mpc workspace where no tf2_msgs is installed.
  </description>
  <maintainer email="maintainers@quad-mpc.dev">quad_mpc maintainers</maintainer>
  <license>BSD</license>
  <url type="website">https://github.com/ros2/geometry2/tree/jazzy/tf2_msgs</url>
  <author>Eitan Marder-Eppstein</author>
  <author>Tully Foote</author>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>builtin_interfaces</depend>
  <depend>geometry_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
