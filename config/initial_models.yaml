# Parameters of initial_models_node (xdrr_ros/nodes/initial_models_node.py).
# Use: initial_models_node --ros-args --params-file config/initial_models.yaml
initial_models_node:
  ros__parameters:
    # Vertebra JSON file (schema xdrr_ros/vertebrae/v1, see xdrr_ros/anatomy/vertebra_io.py); "" = none.
    vertebra_file: ""
    # World frame the models are published in; the file's frame_id must match.
    frame_id: "xray_world"
    # Re-read the file and republish every this many seconds (0 = at start-up and on parameter changes only;
    # the topic is transient local, late subscribers still get the last message).
    republish_period: 0.0
