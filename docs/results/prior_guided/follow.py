# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Does the translated middle vertebra stay at the truth or follow the initial models (crop and prior)? The
initial models = the mean shapes at the truth poses moved d mm in the image plane (x in PA, y in lateral);
prints the centroid error (mm) of the translated middle channel, validation variants 200-201."""
import numpy as np

from xdrr_ros.anatomy.vertebra import VertebraModel
from xdrr_ros.drr.renderer import MeshDRRRenderer
from xdrr_ros.evaluation.translator_quality import centroid
from xdrr_ros.phantom.models import ct_vertebra_models
from xdrr_ros.translation import dataset as ds
from xdrr_ros.translation.prior import trio
from xdrr_ros.translation.translator import Translator

LEVELS = ("T4", "T8", "L1", "T6", "T10")
OFFSETS_MM = (0.0, 3.0, 6.0, 10.0)


def moved_models(level, variant, templates, offset):
    out = {}
    for x in [x for x in trio(level, variant.models) if x is not None]:
        pose = variant.models[x].pose.copy()
        pose[:3, 3] += offset
        out[x] = VertebraModel(x, templates[x].mesh, templates[x].landmarks_local, pose)
    return out


def main():
    translator, templates, renderer = Translator(), ct_vertebra_models(), MeshDRRRenderer(backend="cpu")
    errors = {}
    for seed in (200, 201):
        d = ds.variant_data(seed)
        for view, axis in (("pa", np.array([1.0, 0, 0])), ("lat", np.array([0, 1.0, 0]))):
            display = ds.standard_display(d, view)
            for lv in LEVELS:
                gt = d.models[lv]
                renderer.add_object(lv, gt.mesh)
                for dmm in OFFSETS_MM:
                    models = moved_models(lv, d, templates, dmm * axis)
                    res = translator.translate(display, view, d.views[view], models, labels=[lv])[lv]
                    pv = d.views[view].with_patch_transform(res.a, translator.size, translator.size)
                    renderer.set_views([pv])
                    truth = renderer.render(lv, gt.pose[None])[0, 0]
                    px_per_mm = np.linalg.norm(pv.project(gt.pose[:3, 3] + axis) - pv.project(gt.pose[:3, 3]))
                    e = np.linalg.norm(centroid(res.image[1]) - centroid(truth)) / px_per_mm
                    errors.setdefault((lv in ds.HELD_OUT_LEVELS, dmm), []).append(e)
                renderer.remove_object(lv)
    for (held, dmm), e in sorted(errors.items()):
        print("held-out" if held else "train   ", f"initial off {dmm:4.1f} mm: output centroid error "
              f"{np.mean(e):.2f} mm (n={len(e)})")


if __name__ == "__main__":
    main()
