# Parameters of translator_node (xdrr_ros/nodes/translator_node.py).
# Use: translator_node --ros-args --params-file config/translator.yaml
translator_node:
  ros__parameters:
    autostart: true              # configure (load the weights) and activate at start-up
    frame_id: "xray_world"       # world frame of the calibrations and models
    weights_dir: ""              # "" = the shipped weights (xdrr_ros/translation/weights/)
    patch_size: 0                # patch side (px) the weights must have; 0 = the weights' own
    sync_tolerance: 0.05         # s: max stamp difference within the four X-ray messages of a set
    max_age: 5.0                 # s: messages this much older than the newest stamp are stale (dropped)
    uncertainty_passes: 0        # stochastic dropout passes for DrrPatch.uncertainty (0 = none)
    bone_bright: true            # bone is bright in the X-ray images
    publish_xray_patch: true     # each DrrPatch also carries its X-ray patch (the registration's xray_weight)
    mesh_source: "auto"          # auto | message | phantom_ct: meshes that size each vertebra's patch
    image_reliability: "reliable"  # reliable | best_effort (QoS of the X-ray subscriptions)
    threads: 0                   # torch threads (0 = default)
    max_image_pixels: 16777216   # most pixels (width x height) of an X-ray image / its CameraInfo (4096^2); larger: rejected
    max_mesh_faces: 1000000      # most triangles (and vertices) of an initial model's message mesh; larger: rejected
    follow_spine: true           # crop a pair about the latest regularised spine (xdrr/spine) when it is recent
    spine_max_age: 30.0          # s (by stamp): an older spine is not used; the initial models are
