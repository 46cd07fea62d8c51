# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Real-CT phantom (issue #3): the bundled CT and its TotalSegmentator labels, vertebra models with
ground-truth poses, biplanar X-ray simulation, deformed patient variants and ground-truth DRR patches.

Entry points: :func:`xdrr_ros.phantom.ct.load_ct`, :func:`xdrr_ros.phantom.models.ct_vertebra_models`,
:func:`xdrr_ros.phantom.geometry.biplanar_views`, :func:`xdrr_ros.phantom.xray.simulate_xray`,
:func:`xdrr_ros.phantom.variants.make_variant`, :func:`xdrr_ros.phantom.ground_truth.ground_truth_patches`.
No ROS imports.
"""
