"""Throw-away: does the translated middle vertebra stay at the truth or follow the initial model (crop + prior)?
Initial = mean shape at the truth pose shifted by d mm along world x / z; output centroid error in mm."""
import sys, numpy as np
from xdrr_ros.anatomy.vertebra import VertebraModel
from xdrr_ros.phantom.models import ct_vertebra_models
from xdrr_ros.translation import dataset as ds
from xdrr_ros.translation.translator import Translator
from xdrr_ros.translation.prior import trio
from xdrr_ros.evaluation.translator_quality import centroid
from xdrr_ros.drr.renderer import MeshDRRRenderer

def main():
    t = Translator()
    tpl = ct_vertebra_models()
    r = MeshDRRRenderer(backend="cpu")
    out = {}
    for seed in (200, 201):
        d = ds.variant_data(seed)
        for view in ("pa", "lat"):
            disp = ds.standard_display(d, view)
            axis = np.array([1.0, 0, 0]) if view == "pa" else np.array([0, 1.0, 0])   # in-plane lateral / AP
            for lv in ("T4", "T8", "L1", "T6", "T10"):
                gt = d.models[lv]
                r.add_object(lv, gt.mesh)
                for dmm in (0.0, 3.0, 6.0, 10.0):
                    models = {}
                    for x in trio(lv, d.models):
                        if x is None: continue
                        p = d.models[x].pose.copy(); p[:3, 3] += dmm * axis
                        models[x] = VertebraModel(x, tpl[x].mesh, tpl[x].landmarks_local, p)
                    res = t.translate(disp, view, d.views[view], models, labels=[lv])[lv]
                    pv = d.views[view].with_patch_transform(res.a, t.size, t.size)
                    r.set_views([pv])
                    truth = r.render(lv, gt.pose[None])[0, 0]
                    # px per mm at the vertebra
                    c0 = pv.project(gt.pose[:3, 3]); c1 = pv.project(gt.pose[:3, 3] + axis)
                    ppm = np.linalg.norm(c1 - c0)
                    e = np.linalg.norm(centroid(res.image[1]) - centroid(truth)) / ppm
                    out.setdefault((lv in ds.HELD_OUT_LEVELS, dmm), []).append(e)
                r.remove_object(lv)
    for k in sorted(out):
        print(("held-out" if k[0] else "train   "), f"initial off {k[1]:4.1f} mm: output centroid error {np.mean(out[k]):.2f} mm (n={len(out[k])})")

if __name__ == "__main__":
    main()
