# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""C-arm-like biplanar view definitions (PA + LAT) as :class:`ProjectionModel` (world LPS mm -> pixels).

* **pa** (frontal, posterior-anterior): source POSTERIOR of the patient, beam towards anterior (world -y),
  detector in front.
  Image as seen from the source: u (right) -> patient RIGHT (world -x), v (down) -> inferior (world -z).
* **lat** (lateral): source on the patient's RIGHT, beam towards patient left (world +x), detector on the
  left. u (right) -> anterior (world -y), v (down) -> inferior. (A proper pinhole cannot mirror the image,
  so these are the source's-eye images.)

Defaults (:class:`CArmGeometry`): source-isocentre 1000 mm, source-detector 1500 mm (magnification 1.5 at the
isocentre), detector 1024 x 1024 at 0.6 mm pitch (614 mm, i.e. 410 mm at the isocentre, 0.4 mm per pixel
there: the T1-L2 labels of this CT span 330 mm craniocaudally and a deformed, jittered variant must still
fit; a 43 cm panel would cut T1 or L2), principal point at the detector centre, isocentre at the centre of the
T1-L2 body centres.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..geometry.pose import euler_to_matrix
from ..geometry.projection import VIEW_NAMES, ProjectionModel

# (beam direction source -> detector, image-down direction) in world LPS
_VIEW_AXES = {"pa": ((0.0, -1.0, 0.0), (0.0, 0.0, -1.0)), "lat": ((1.0, 0.0, 0.0), (0.0, 0.0, -1.0))}


@dataclass(frozen=True)
class CArmGeometry:
    """Source-isocentre / source-detector distances (mm), detector size (px) and pitch (mm)."""

    source_to_isocentre_mm: float = 1000.0
    source_to_detector_mm: float = 1500.0
    width: int = 1024
    height: int = 1024
    pixel_mm: float = 0.6

    def scaled(self, width, height=None):
        """Same field of view at another detector resolution."""
        height = width if height is None else height
        return replace(self, width=int(width), height=int(height), pixel_mm=self.pixel_mm * self.width / width)


def carm_view(beam_direction, image_down, isocentre, geometry=CArmGeometry(), principal_offset_px=(0.0, 0.0)):
    """One view: beam direction (source -> detector), the world direction that points down the image, the
    isocentre (mm) -> ProjectionModel. The source sits at isocentre - SID * beam."""
    z = np.asarray(beam_direction, float)
    z /= np.linalg.norm(z)
    y = np.asarray(image_down, float)
    y = y - np.dot(y, z) * z
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    r = np.stack([x, y, z])
    source = np.asarray(isocentre, float) - geometry.source_to_isocentre_mm * z
    f = geometry.source_to_detector_mm / geometry.pixel_mm
    k = np.array([[f, 0.0, (geometry.width - 1) / 2 + principal_offset_px[0]],
                  [0.0, f, (geometry.height - 1) / 2 + principal_offset_px[1]],
                  [0.0, 0.0, 1.0]])
    return ProjectionModel.from_krt(k, r, -r @ source, geometry.width, geometry.height)


def default_isocentre(models=None):
    """Centre of the bounding box of the body centres (VBC) of the given / all complete CT vertebrae."""
    if models is None:
        from .models import ct_vertebra_models

        models = ct_vertebra_models()
    vbc = np.array([m.pose[:3, 3] for m in models.values()])
    return 0.5 * (vbc.min(axis=0) + vbc.max(axis=0))


def biplanar_views(isocentre=None, geometry=CArmGeometry(), rng=None, jitter=None):
    """{"pa": ProjectionModel, "lat": ProjectionModel}. With ``rng`` (np.random.Generator) each view is
    jittered: C-arm rotation about the isocentre (``jitter['deg']``, default 1.5 deg per axis), isocentre shift
    (``'mm'``, 3 mm), source distance (``'sid_mm'``, 15 mm) and principal point (``'px'``, 4 px)."""
    iso = default_isocentre() if isocentre is None else np.asarray(isocentre, float)
    jit = {"deg": 1.5, "mm": 3.0, "sid_mm": 15.0, "px": 4.0, **(jitter or {})}
    views = {}
    for name in VIEW_NAMES:
        beam, down = (np.asarray(a) for a in _VIEW_AXES[name])
        g, c, pp = geometry, iso, (0.0, 0.0)
        if rng is not None:
            rot = euler_to_matrix(rng.uniform(-jit["deg"], jit["deg"], 3))
            beam, down = rot @ beam, rot @ down
            c = iso + rng.uniform(-jit["mm"], jit["mm"], 3)
            g = replace(geometry, source_to_isocentre_mm=geometry.source_to_isocentre_mm
                        + rng.uniform(-jit["sid_mm"], jit["sid_mm"]))
            pp = tuple(rng.uniform(-jit["px"], jit["px"], 2))
        views[name] = carm_view(beam, down, c, g, pp)
    return views
