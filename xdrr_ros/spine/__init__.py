# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The spine model (paper Sec. IV.C, [14]): chain of vertebra poses with inter-vertebral statistics, robust
fit to body centres or landmarks, initialisation, triangulation of picks, regularisation after registration
and the clinical measures (Cobb, kyphosis, lordosis, AVR). Pure numpy / scipy, no ROS.

    stats = spine_statistics(ct_vertebra_models())                 # template CT, T1..L2
    models = initial_models(centres, stats, templates)             # mean shapes at the initial poses
    reg = regularise(stats, registered_models, weights)            # after registration
    measures = clinical_measures({lv: m.pose for lv, m in reg.models.items()})
"""
from .clinical import ClinicalMeasures, CobbAngle, clinical_measures, cobb_angles, tilts_and_rotation
from .fit import SpineFit, fit_spine
from .initialisation import initial_models, initial_poses, simulate_centre_detections
from .model import SpineStatistics, spine_statistics
from .regularisation import Regularisation, confidence_weight, regularise, result_weight
from .triangulation import Triangulation, centres_from_picks, triangulate

__all__ = ["ClinicalMeasures", "CobbAngle", "Regularisation", "SpineFit", "SpineStatistics", "Triangulation",
           "centres_from_picks", "clinical_measures", "cobb_angles", "confidence_weight", "fit_spine",
           "initial_models", "initial_poses", "regularise", "result_weight", "simulate_centre_detections",
           "spine_statistics", "tilts_and_rotation", "triangulate"]
