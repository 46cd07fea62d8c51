# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The ground-truth cases the experiments run on: the real CT of the phantom module, or a synthetic stand-in."""
from __future__ import annotations

from dataclasses import dataclass

from ..anatomy.labels import level_index, neighbours, sort_cranial_to_caudal
from ..geometry.projection import VIEW_NAMES


@dataclass
class Case:
    """Ground truth of a spine: vertebrae (label -> VertebraModel with its world pose) and full views."""

    vertebrae: dict
    views: list
    source: str


def phantom_case(levels=None):
    """The real-CT case: the phantom's ground-truth vertebra models (``phantom.models.ct_vertebra_models``,
    all complete levels by default) and its default biplanar C-arm views [pa, lat]."""
    from ..phantom.geometry import biplanar_views
    from ..phantom.models import ct_vertebra_models

    views = biplanar_views()
    return Case(ct_vertebra_models(levels), [views[n] for n in VIEW_NAMES],
                "real CT (DiffDRR bundled CT, TotalSegmentator labels): phantom.models ground-truth meshes")


def synthetic_case(levels, spacing_mm=32.0):
    """A development stand-in: synthetic vertebrae stacked along z (each level with both neighbours)."""
    from ..drr.synthetic import ap_lat_views
    from .synthetic import synthetic_vertebra, world_pose

    labels = set()
    for lv in levels:
        labels.update(x for x in (lv, *neighbours(lv)) if x)
    labels = sort_cranial_to_caudal(labels)
    top = level_index(labels[0])
    verts = {}
    for lv in labels:
        m = synthetic_vertebra(lv)
        m.pose = world_pose((0.0, 0.0, 0.0), (0.0, 0.0, -spacing_mm * (level_index(lv) - top)))
        verts[lv] = m
    return Case(verts, ap_lat_views(size=1024, field_mm=256.0), "synthetic (stacked primitive vertebrae)")
