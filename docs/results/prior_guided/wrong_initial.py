# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Wrong-initial-model fault: Table III's trials (validation variants, rigid NCC on the translated middle
channel, the shipped calibration's statuses) with all three initial models (and the start) moved D mm along a
seeded random world direction. Weights from XDRR_TRANSLATOR_WEIGHTS (shipped when unset).

usage: wrong_initial.py D OUT.json
"""
import json
import os
import sys

import numpy as np

LEVELS = ("T4", "T8", "L1", "T6", "T10", "T12")
HELD_OUT = ("T4", "T8", "L1")


def trials(shift_mm=0.0, seed=0, n=5):
    """Yield (registrar, model name, truth, start pose, initial models, displays, views, trial k) of every
    trial: the validation variants x :data:`LEVELS` x ``n`` seeded starts, everything moved ``shift_mm``."""
    from xdrr_ros.evaluation.errors import random_starts
    from xdrr_ros.evaluation.target_comparison import trial_config, trial_initial_models
    from xdrr_ros.geometry.pose import pose_vector_to_matrix
    from xdrr_ros.phantom.models import ct_vertebra_models
    from xdrr_ros.registration import VertebraRegistrar
    from xdrr_ros.translation import dataset as ds

    data = ds.load_variants(ds.case_seeds(seed, 2, True))
    templates = ct_vertebra_models()
    starts = random_starts(n, seed)
    registrar = VertebraRegistrar(trial_config(seed))
    for d in data:
        displays = {v: ds.standard_display(d, v) for v in d.views}
        for lv in LEVELS:
            gt = d.models[lv]
            name = f"{d.seed}/{lv}"
            registrar.add_model(name, gt.mesh, gt.landmarks_local)
            for k, dv in enumerate(starts):
                rng = np.random.default_rng([seed, d.seed, k, 5])
                direction = np.random.default_rng([seed, d.seed, k, 9]).normal(size=3)
                move = np.eye(4)
                move[:3, 3] = shift_mm * direction / np.linalg.norm(direction)
                initial = trial_initial_models(lv, gt.pose @ pose_vector_to_matrix(dv), d.models, templates, rng)
                initial = {x: type(m)(m.label, m.mesh, m.landmarks_local, move @ m.pose) for x, m in initial.items()}
                yield registrar, name, gt, initial[lv].pose, initial, displays, d.views, k


def main():
    from xdrr_ros.evaluation.errors import landmark_rms
    from xdrr_ros.evaluation.target_comparison import _targets
    from xdrr_ros.translation.translator import Translator

    shift_mm, out = float(sys.argv[1]), sys.argv[2]
    translator = Translator()
    rows = []
    for registrar, name, gt, start, initial, displays, views, k in trials(shift_mm):
        lv = gt.label
        pviews, images, _ = _targets(translator, displays, views, lv, initial, 0)["translated"]
        res = registrar.register(name, pviews, images, start, metric="NCC", seed=k)
        rows.append({"variant": int(name.split("/")[0]), "level": lv, "trial": k, "status": res.status.name,
                     "confidence": float(res.confidence),
                     "start_mm": landmark_rms(initial[lv].landmarks_world(), gt.landmarks_world()),
                     "rms_mm": landmark_rms(res.landmarks_world, gt.landmarks_world())})
    summary = {"shift_mm": shift_mm, "weights": os.environ.get("XDRR_TRANSLATOR_WEIGHTS", "shipped")}
    for key, inside in (("heldout", True), ("train", False)):
        rs = [r for r in rows if (r["level"] in HELD_OUT) == inside]
        e = np.array([r["rms_mm"] for r in rs])
        summary[key] = {"start_mm": float(np.mean([r["start_mm"] for r in rs])), "rms_mm": float(e.mean()),
                        "share_below_2mm": float((e < 2).mean()),
                        "reported_ok": int(sum(r["status"] == "OK" for r in rs)),
                        "bad_reported_ok": int(sum(r["status"] == "OK" and r["rms_mm"] >= 2 for r in rs)),
                        "n": len(rs)}
    print(json.dumps(summary))
    json.dump({"summary": summary, "rows": rows}, open(out, "w"), indent=1)


if __name__ == "__main__":
    main()
