# Copyright 2026 xdrr_ros authors. Apache-2.0.
# The messages of the standard ROS 2 interface package tf2_msgs (ros2/geometry2, Jazzy), built by
# tools/setup_env.sh ONLY when tf2_msgs is not installed (the ROS PyPI wheels lack it; a real Jazzy install
# provides it and this is never built). Same names and fields, so the same type hashes; the LookupTransform
# action of the full package is left out (it would need action_msgs).
cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TF2Error.msg"
  "msg/TFMessage.msg"
  DEPENDENCIES builtin_interfaces geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
