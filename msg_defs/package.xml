<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>xdrr_msgs</name>
  <version>0.1.0</version>
  <description>
    Message definitions of xdrr_ros (3D spine reconstruction from biplanar X-rays): vertebra models, DRR
    patches, per-vertebra registration results and the reconstructed spine with its clinical measures.
    SI units (metres, radians) and quaternions, REP-103.
  </description>
  <maintainer email="xdrr_ros@example.org">xdrr_ros authors</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>shape_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
