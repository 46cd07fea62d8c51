# Parameters of spine_model_node (xdrr_ros/nodes/spine_model_node.py).
# Use: spine_model_node --ros-args --params-file config/spine_model.yaml
spine_model_node:
  ros__parameters:
    autostart: true              # build the spine core (template statistics) and activate at start-up
    frame_id: "xray_world"       # world frame of centres, models and results
    # labels of the body centres in input order (xdrr/body_centres, and the i-th pick per view)
    levels: ["T1", "T2", "T3", "T4", "T5", "T6", "T7", "T8", "T9", "T10", "T11", "T12", "L1", "L2"]
    marker_faces: 1500           # faces per vertebra marker; 0 = no markers
    shape_modes: 10              # markers: modes of each level's shape model (= registration's shape_modes); 0 = mean shapes
    update_max_age: 30.0         # s: a later pair this soon is an update (the last spine moved, not the detections)
