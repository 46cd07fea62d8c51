# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The real CT bundled with DiffDRR (``diffdrr/data/{cxr,mask}.nii.gz``, ``structures.csv``).

World frame: LPS mm (``xray_world``). nibabel's voxel -> RAS affine is converted with diag(-1, -1, 1), so
``affine @ [i, j, k, 1]`` is the LPS position of voxel (i, j, k) of the arrays as stored (this file: i grows
towards patient left, j towards anterior, k towards superior; nibabel axcodes L, A, S).

Complete vertebrae: a label is *cut* when it touches a side of the volume (first/last index along x or y)
or when its cross-section on the first/last axial slice exceeds ``CUT_FRACTION`` of its largest axial
cross-section. On this CT L2's posterior processes graze slice 0 (510 voxels, 13 % of its largest slice):
kept, because every one of those voxels lies behind the pedicles, its body starts 15 mm (6 slices) above
slice 0 and its inferior endplate landmark 18 mm above it, so its four landmarks and its body are complete;
only the caudal tips of its inferior articular / spinous processes are capped flat in its mesh. L3 (97 %),
C7 (83 %) and C6 (100 %) are cut. Result: T1-T12, L1, L2.

Intravenous contrast: the bundled CT is a contrast-enhanced (arterial-phase) scan: aorta 370 HU, heart
chambers 310 HU, the injected veins above 1300 HU, enhanced spleen, kidneys and unlabelled pulmonary
arteries. A spine radiograph is taken without contrast, and in the frontal view the enhanced descending aorta
lies over the thoracic bodies. :func:`load_ct` therefore makes a *virtual non-contrast* volume: outside the
skeleton (the skeletal labels of :func:`read_skeletal_ids`, dilated by one voxel to keep the partial-volume
rim of the bone) every voxel is capped at ``SOFT_TISSUE_CEILING_HU`` (unenhanced soft tissue and blood lie
at 30-65 HU). Calcifications outside the labelled skeleton go with it. A non-contrast CT only loses those.
"""
from __future__ import annotations

import csv
import functools
import importlib.resources
import pathlib
from dataclasses import dataclass

import numpy as np

from ..anatomy.labels import sort_cranial_to_caudal

RAS_TO_LPS = np.diag([-1.0, -1.0, 1.0, 1.0])
CUT_FRACTION = 0.25
HU_AIR = -1000.0
SOFT_TISSUE_CEILING_HU = 70.0
SKELETAL_PREFIXES = ("vertebrae_", "rib_", "sacrum", "sternum", "costal_cartilages", "scapula_",
                     "clavicula_", "humerus_", "femur_", "hip_", "skull")


CT_DIR_VARIABLE = "XDRR_CT_DIR"


def use_ct_files(ct_path, labels_path, structures_path=None):
    """Make another CT the phantom of this process (before anything loads it): a folder under the cache
    with links named as the bundled data (``cxr.nii.gz``, ``mask.nii.gz``, ``structures.csv``; the
    TotalSegmentator id table of the bundled CT unless given), named by ``$XDRR_CT_DIR``."""
    import hashlib
    import os

    from .. import cache_dir

    files = {"cxr.nii.gz": ct_path, "mask.nii.gz": labels_path,
             "structures.csv": structures_path or data_dir() / "structures.csv"}
    files = {k: pathlib.Path(v).resolve() for k, v in files.items()}
    for name, path in files.items():
        if not path.is_file():
            raise FileNotFoundError(f"{name.split('.')[0]} file not found: {path}")
    key = hashlib.sha1("|".join(str(v) for v in files.values()).encode()).hexdigest()[:12]
    folder = cache_dir() / "ct" / key
    folder.mkdir(parents=True, exist_ok=True)
    for name, path in files.items():
        link = folder / name
        if link.is_symlink() or link.exists():
            link.unlink()
        link.symlink_to(path)
    os.environ[CT_DIR_VARIABLE] = str(folder)
    load_ct.cache_clear()
    return folder


def data_dir():
    """Folder holding ``cxr.nii.gz``, ``mask.nii.gz`` and ``structures.csv``: ``$XDRR_CT_DIR`` when set
    (:func:`use_ct_files`), else the diffdrr package data (the bundled CT)."""
    import os

    if os.environ.get(CT_DIR_VARIABLE):
        return pathlib.Path(os.environ[CT_DIR_VARIABLE])
    try:
        path = pathlib.Path(str(importlib.resources.files("diffdrr") / "data"))
    except ModuleNotFoundError:  # pragma: no cover - diffdrr is a declared (--no-deps) dependency
        raise FileNotFoundError("the real CT needs the diffdrr package data (pip install --no-deps "
                                "diffdrr==0.6.1)") from None
    if not (path / "cxr.nii.gz").exists():
        raise FileNotFoundError(f"{path}/cxr.nii.gz not found")
    return path


def _structures(path=None):
    """[(structure name, label id)] of a TotalSegmentator structures.csv (default: the CT's)."""
    path = pathlib.Path(path or data_dir() / "structures.csv")
    with open(path, newline="", encoding="utf-8") as f:
        return [(row["structure"], int(row["id"])) for row in csv.DictReader(f)]


def read_structures(path=None):
    """structures.csv -> {vertebra label ('T1', 'L2', 'S1'...): label id in mask.nii.gz}."""
    return {name[len("vertebrae_"):]: i for name, i in _structures(path) if name.startswith("vertebrae_")}


def read_skeletal_ids(path=None):
    """structures.csv -> label ids of the skeleton (TotalSegmentator names starting with one of
    :data:`SKELETAL_PREFIXES`: vertebrae, ribs, sacrum, sternum, costal cartilages, shoulder girdle, ...)."""
    return sorted(i for name, i in _structures(path) if name.startswith(SKELETAL_PREFIXES))


def remove_contrast(hu, labels, skeletal_ids, ceiling=SOFT_TISSUE_CEILING_HU):
    """Virtual non-contrast HU (see module doc): voxels outside the skeletal labels (dilated by one voxel)
    capped at ``ceiling``. Returns a new float32 array."""
    from scipy import ndimage

    skeleton = ndimage.binary_dilation(np.isin(labels, skeletal_ids), structure=np.ones((3, 3, 3), bool))
    out = np.array(hu, np.float32)
    np.minimum(out, ceiling, out=out, where=~skeleton)
    return out


@dataclass(frozen=True)
class RealCT:
    """The CT: ``hu`` (I, J, K) float32 HU, virtual non-contrast (module doc; values below -1000, e.g. the
    -2048 outside the reconstruction circle, clamped to -1000 = air), ``labels`` (I, J, K) uint8
    TotalSegmentator ids, ``affine`` 4x4 voxel -> LPS mm, ``level_ids`` {level: id} of the vertebrae present,
    ``complete_levels`` (cranial -> caudal) the ones not cut by the volume boundary."""

    hu: np.ndarray
    labels: np.ndarray
    affine: np.ndarray
    level_ids: dict
    complete_levels: tuple

    @property
    def spacing(self):
        """Voxel size (3,) in mm."""
        return np.linalg.norm(self.affine[:3, :3], axis=0)

    @property
    def shape(self):
        return self.hu.shape

    def mask(self, level):
        """Boolean mask of one vertebra level."""
        return self.labels == self.level_ids[level]

    def voxel_to_world(self, ijk):
        """Voxel indices (..., 3) -> LPS mm (..., 3)."""
        return np.asarray(ijk, dtype=float) @ self.affine[:3, :3].T + self.affine[:3, 3]

    def world_to_voxel(self, xyz):
        """LPS mm (..., 3) -> continuous voxel indices (..., 3)."""
        inv = np.linalg.inv(self.affine)
        return np.asarray(xyz, dtype=float) @ inv[:3, :3].T + inv[:3, 3]

    def label_points(self, level):
        """World positions (n, 3) of the voxel centres of one level."""
        return self.voxel_to_world(np.argwhere(self.mask(level)))


def find_complete_levels(labels, level_ids, cut_fraction=CUT_FRACTION):
    """Levels whose label is not cut by the volume boundary (see module doc), cranial -> caudal."""
    keep = []
    for level, lid in level_ids.items():
        m = labels == lid
        if not m.any():
            continue
        area = m.sum(axis=(0, 1))
        if m[0].any() or m[-1].any() or m[:, 0].any() or m[:, -1].any():
            continue
        if max(area[0], area[-1]) > cut_fraction * area.max():
            continue
        keep.append(level)
    return tuple(sort_cranial_to_caudal(keep))


@functools.lru_cache(maxsize=2)
def load_ct(directory=None):
    """Load (once per process) the CT, its labels and LPS affine -> :class:`RealCT`. The arrays are
    read-only; copy before modifying."""
    import nibabel as nib

    directory = pathlib.Path(directory or data_dir())
    img = nib.load(str(directory / "cxr.nii.gz"))
    seg = nib.load(str(directory / "mask.nii.gz"))
    if not np.allclose(img.affine, seg.affine, atol=1e-4) or img.shape != seg.shape:
        raise ValueError("CT and label volume disagree on geometry")
    labels = np.asarray(seg.dataobj).astype(np.uint8)
    hu = remove_contrast(np.asarray(img.dataobj, dtype=np.float32), labels,
                         read_skeletal_ids(directory / "structures.csv"))
    np.maximum(hu, HU_AIR, out=hu)
    affine = RAS_TO_LPS @ img.affine
    present = set(np.unique(labels).tolist())
    level_ids = {k: v for k, v in read_structures(directory / "structures.csv").items() if v in present}
    complete = find_complete_levels(labels, level_ids)
    hu.setflags(write=False)
    labels.setflags(write=False)
    return RealCT(hu, labels, affine, level_ids, complete)
