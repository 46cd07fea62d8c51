rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 16000000000
  starting_time:
    nanoseconds_since_epoch: 1000000000000000000
  message_count: 12
  topics_with_message_count:
  - topic_metadata:
      name: /xray/pa/image
      type: sensor_msgs/msg/Image
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 2
        reliability: reliable
        durability: volatile
        deadline:
          sec: 0
          nsec: 0
        lifespan:
          sec: 0
          nsec: 0
        liveliness: system_default
        liveliness_lease_duration:
          sec: 0
          nsec: 0
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
    message_count: 2
  - topic_metadata:
      name: /xray/pa/camera_info
      type: sensor_msgs/msg/CameraInfo
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 2
        reliability: reliable
        durability: volatile
        deadline:
          sec: 0
          nsec: 0
        lifespan:
          sec: 0
          nsec: 0
        liveliness: system_default
        liveliness_lease_duration:
          sec: 0
          nsec: 0
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_b3dfd68ff46c9d56c80fd3bd4ed22c7a4ddce8c8348f2f59c299e73118e7e275
    message_count: 2
  - topic_metadata:
      name: /xray/lat/image
      type: sensor_msgs/msg/Image
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 2
        reliability: reliable
        durability: volatile
        deadline:
          sec: 0
          nsec: 0
        lifespan:
          sec: 0
          nsec: 0
        liveliness: system_default
        liveliness_lease_duration:
          sec: 0
          nsec: 0
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
    message_count: 2
  - topic_metadata:
      name: /xray/lat/camera_info
      type: sensor_msgs/msg/CameraInfo
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 2
        reliability: reliable
        durability: volatile
        deadline:
          sec: 0
          nsec: 0
        lifespan:
          sec: 0
          nsec: 0
        liveliness: system_default
        liveliness_lease_duration:
          sec: 0
          nsec: 0
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_b3dfd68ff46c9d56c80fd3bd4ed22c7a4ddce8c8348f2f59c299e73118e7e275
    message_count: 2
  - topic_metadata:
      name: /xdrr/body_centres
      type: geometry_msgs/msg/PoseArray
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 0
          nsec: 0
        lifespan:
          sec: 0
          nsec: 0
        liveliness: system_default
        liveliness_lease_duration:
          sec: 0
          nsec: 0
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_af0cc36d190e104d546d168d6b39df04fa4b4ccecf59cb4c9ed328d3d5004aa0
    message_count: 1
  - topic_metadata:
      name: /xdrr/initial_models
      type: xdrr_msgs/msg/VertebraModelArray
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 0
          nsec: 0
        lifespan:
          sec: 0
          nsec: 0
        liveliness: system_default
        liveliness_lease_duration:
          sec: 0
          nsec: 0
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_5cf67a8d8c3f3bc4586144f58675df467bfa5c008abd4cb83d5e3d83eb00749b
    message_count: 1
  - topic_metadata:
      name: /xdrr/ground_truth
      type: xdrr_msgs/msg/VertebraModelArray
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 0
          nsec: 0
        lifespan:
          sec: 0
          nsec: 0
        liveliness: system_default
        liveliness_lease_duration:
          sec: 0
          nsec: 0
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_5cf67a8d8c3f3bc4586144f58675df467bfa5c008abd4cb83d5e3d83eb00749b
    message_count: 2
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - phantom_seed7_0.mcap
  files:
  - path: phantom_seed7_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1000000000000000000
    duration:
      nanoseconds: 16000000000
    message_count: 12
  custom_data: null
  ros_distro: jazzy
