# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Intensity-based 3D/2D fine registration of one vertebra (paper Eq. 4-5, CMA-ES). No ROS imports.

Public API::

    register(renderer, name, views, targets, initial_pose, config=None, *, weights=None, shape_model=None,
             landmarks_local=None) -> RegistrationResult
    RegistrationConfig(mode='rigid'|'scale'|'nonrigid', metric='NCC', popsize=10, ...)
    RegistrationResult, RegistrationStatus (OK=0, LOW_CONFIDENCE=1, FAILED=2, SKIPPED=3)
    add_registration_object(renderer, name, mesh, modes=None, coarse_faces=1500)  # + decimated twin
    RegistrationCost, Parametrisation (paper Eq. 4 / Eq. 5)
    VertebraRegistrar(config=None).add_model(label, mesh, landmarks_local, shape_model=None)
                                  .register(label, views, targets, initial_pose, weights=None, **overrides)
"""
from .cost import Parametrisation, RegistrationCost
from .optimiser import (COARSE_SUFFIX, XRAY_WEIGHT, RegistrationConfig, add_registration_object, downsampled_views,
                        register)
from .registrar import VertebraRegistrar
from .result import (STATUS_FAILED, STATUS_LOW_CONFIDENCE, STATUS_OK, STATUS_SKIPPED, RegistrationResult,
                     RegistrationStatus, confidence_from_ncc)

__all__ = ["register", "RegistrationConfig", "RegistrationResult", "RegistrationStatus", "RegistrationCost",
           "Parametrisation", "add_registration_object", "COARSE_SUFFIX", "downsampled_views",
           "confidence_from_ncc", "VertebraRegistrar", "XRAY_WEIGHT",
           "STATUS_OK", "STATUS_LOW_CONFIDENCE", "STATUS_FAILED", "STATUS_SKIPPED"]
