# Parameters of registration_node (xdrr_ros/nodes/registration_node.py). SI units: m, rad, s.
# Use: registration_node --ros-args --params-file config/registration.yaml
registration_node:
  ros__parameters:
    autostart: true              # create the renderer and activate at start-up
    frame_id: "xray_world"       # world frame of the models and results
    mesh_source: "auto"          # auto | message | phantom_ct
    metric: "NCC"                # NCC | NGI | NCC_GRAD | NMI | SSD
    mode: "rigid"                # rigid | scale | nonrigid (the pipeline's: mean shapes + shape modes; xdrr session)
    shape_modes: 10              # nonrigid: shape modes per level (MLS + PCA of the node's mesh)
    shape_bound_sd: 1.0          # nonrigid: search bound of each shape coefficient (SDs), the pipeline's
    xray_weight: 2.0             # NCC on gradients against DrrPatch.xray_patch, times this, added per view; 0 = off
    popsize: 10                  # CMA-ES population
    translation_range: 0.005     # m, per axis about the start
    rotation_range: 0.1745329252 # rad (10 deg), per axis about the start
    max_evaluations: 0           # per vertebra; 0 = the core's default
    restarts: 0                  # extra runs while the confidence is low (module doc: 0 on translated patches)
    seed: 0
    low_confidence: 0.9
    failed_confidence: 0.3
    confidence_calibration: "package"  # package (the shipped rigid + nonrigid ones) | a JSON path | "" (raw NCC rule)
    workers: 2                   # registration worker processes (1: in the node's process); same results
    warm_start: true             # start from the last usable result when recent
    warm_start_max_age: 30.0     # s (by stamp)
    warm_start_search: update    # warm starts: the update's smaller search (rigid at the last shape, +-5 mm / +-4 deg), or full
    marker_faces: 1500           # faces per vertebra marker; 0 = no markers
    tf_prefix: "vertebra_"       # TF child frame = <tf_prefix><label>
    max_patch_pixels: 1048576    # most pixels (width x height) of a DRR patch (1024^2); larger: rejected
    max_mesh_faces: 1000000      # most triangles (and vertices) of an initial model's message mesh; larger: rejected
    follow_spine: true           # warm-start from the latest regularised spine (xdrr/spine) when it is the newest start
    spine_max_age: 30.0          # s (by stamp): an older spine is not a warm start
