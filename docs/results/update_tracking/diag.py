# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The tracking alone on the first moved pair of a variant, from the first pipeline's result (throw-away,
2026-12-22; needs ``git apply docs/results/update_tracking/tracking.patch``).

usage: tools/venv_exec.sh python docs/results/update_tracking/diag.py [SEED] [display|soft|bone|mesh]
"""
import os
import pickle
import sys

import numpy as np

from xdrr_ros.evaluation.update import moved_variant_data
from xdrr_ros.geometry.pose import apply_transform
from xdrr_ros.geometry.projection import VIEW_NAMES
from xdrr_ros.spine.tracking import track_spine
from xdrr_ros.translation.dataset import standard_display, variant_data


def first_result(seed):
    """The first pipeline's final models of variant ``seed`` (cached in /tmp)."""
    path = f"/tmp/update_tracking_last_{seed}.pkl"
    if not os.path.exists(path):
        from xdrr_ros.evaluation.pipeline import build_setup, load_case, pipeline_config, run_pipeline_once
        from xdrr_ros.spine.initialisation import DEFAULT_DETECTION_SD_MM

        setup = build_setup(pipeline_config(), 10, 2, "translator")
        truth, views, displays = load_case(seed, setup.templates, True)
        stages = run_pipeline_once(setup, truth, views, displays, seed, DEFAULT_DETECTION_SD_MM)[0]
        setup.registrar.close()
        with open(path, "wb") as f:
            pickle.dump(stages["final"], f)
    with open(path, "rb") as f:
        return pickle.load(f)


def mesh_drrs(data):
    """Full-detector mesh DRRs of all ground-truth vertebrae (the ideal images)."""
    from xdrr_ros.drr.renderer import MeshDRRRenderer

    out = {}
    for n in VIEW_NAMES:
        r = MeshDRRRenderer([data.views[n]])
        for lv, m in data.models.items():
            r.add_object(lv, m.mesh)
        img = r.render_objects([(lv, m.pose) for lv, m in data.models.items()])
        out[n] = np.asarray(img, np.float32).reshape(data.views[n].height, data.views[n].width)
    return out


def images(data, kind, noise_seed):
    if kind == "display":
        return {n: standard_display(data, n, seed=noise_seed) for n in VIEW_NAMES}
    if kind == "mesh":
        return mesh_drrs(data)
    return {n: getattr(data, kind)[n].astype(np.float32) for n in VIEW_NAMES}


def main():
    seed = int(sys.argv[1]) if len(sys.argv) > 1 else 1100
    kind = sys.argv[2] if len(sys.argv) > 2 else "display"
    last = first_result(seed)
    d0, d1 = variant_data(seed), moved_variant_data(seed, 1)
    motion = track_spine(last, images(d0, kind, 0), d0.views, images(d1, kind, 1), d1.views)
    true_d, est_d, centre_err, pred_err, last_err = [], [], [], [], []
    for lv, m in last.items():
        true_m = d1.models[lv].pose @ np.linalg.inv(d0.models[lv].pose)
        c = m.pose[:3, 3][None]
        true_d.append(apply_transform(true_m, c)[0] - c[0])
        est_d.append(apply_transform(motion.motions[lv], c)[0] - c[0])
        centre_err.append(np.linalg.norm(true_d[-1] - est_d[-1]))
        lm = m.landmarks_world()
        pred_err.append(np.linalg.norm(apply_transform(motion.motions[lv], lm) - d1.models[lv].landmarks_world(),
                                       axis=1).mean())
        last_err.append(np.linalg.norm(lm - d0.models[lv].landmarks_world(), axis=1).mean())
    true_d, est_d = np.array(true_d), np.array(est_d)
    slopes = [float(np.polyfit(true_d[:, i], est_d[:, i], 1)[0]) for i in range(3)]
    print(f"{kind}: centre error {np.mean(centre_err):.2f} mm, predicted landmarks {np.mean(pred_err):.2f} mm "
          f"(last result {np.mean(last_err):.2f} mm), slopes {np.round(slopes, 2)}, tracked {len(motion.tracked)}")


if __name__ == "__main__":
    main()
