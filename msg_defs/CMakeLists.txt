# Copyright 2026 xdrr_ros authors. Apache-2.0.
# xdrr_msgs: the interface package of xdrr_ros. Builds with colcon in a ROS 2 Jazzy workspace, or with plain
# CMake + Ninja against the ROS PyPI wheels installed into a virtual environment (tools/setup_env.sh).
cmake_minimum_required(VERSION 3.8)
project(xdrr_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(shape_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/VertebraModel.msg"
  "msg/VertebraModelArray.msg"
  "msg/DrrPatch.msg"
  "msg/DrrPatchArray.msg"
  "msg/VertebraRegistration.msg"
  "msg/VertebraRegistrationArray.msg"
  "msg/CobbAngle.msg"
  "msg/SpineReconstruction.msg"
  DEPENDENCIES std_msgs geometry_msgs sensor_msgs shape_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
