# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The real-CT case for the experiments: ground-truth vertebra models and the default biplanar C-arm views
of the phantom module (``phantom.models.ct_vertebra_models``, ``phantom.geometry.biplanar_views``)."""
from __future__ import annotations


def load_phantom_case(levels=None):
    """Case(vertebrae={label: VertebraModel (ground-truth pose)}, views=[PA, LAT], source=...)."""
    from ..geometry.projection import VIEW_NAMES
    from ..phantom.geometry import biplanar_views
    from ..phantom.models import ct_vertebra_models
    from .separation import Case

    models = ct_vertebra_models(levels)
    views = biplanar_views()
    return Case(models, [views[n] for n in VIEW_NAMES],
                "real CT (DiffDRR bundled CT, TotalSegmentator labels): phantom.models ground-truth meshes")
