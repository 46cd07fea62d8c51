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


def main():
    from xdrr_ros.evaluation.errors import landmark_rms, random_starts
    from xdrr_ros.evaluation.target_comparison import _targets, trial_config, trial_initial_models
    from xdrr_ros.geometry.pose import pose_vector_to_matrix
    from xdrr_ros.phantom.models import ct_vertebra_models
    from xdrr_ros.registration import VertebraRegistrar
    from xdrr_ros.translation import dataset as ds
    from xdrr_ros.translation.translator import Translator

    shift_mm, out = float(sys.argv[1]), sys.argv[2]
    seed, trials = 0, 5
    translator = Translator()
    data = ds.load_variants(ds.case_seeds(seed, 2, True))
    templates = ct_vertebra_models()
    starts = random_starts(trials, seed)
    registrar = VertebraRegistrar(trial_config(seed))
    rows = []
    for d in data:
        displays = {n: ds.standard_display(d, n) for n in d.views}
        for lv in ["T4", "T8", "L1", "T6", "T10", "T12"]:
            gt = d.models[lv]
            name = f"{d.seed}/{lv}"
            registrar.add_model(name, gt.mesh, gt.landmarks_local)
            for k, dv in enumerate(starts):
                rng = np.random.default_rng([seed, d.seed, k, 5])
                direction = np.random.default_rng([seed, d.seed, k, 9]).normal(size=3)
                move = np.eye(4)
                move[:3, 3] = shift_mm * direction / np.linalg.norm(direction)
                start = move @ gt.pose @ pose_vector_to_matrix(dv)
                initial = trial_initial_models(lv, gt.pose @ pose_vector_to_matrix(dv), d.models, templates, rng)
                initial = {x: type(m)(m.label, m.mesh, m.landmarks_local, move @ m.pose) for x, m in initial.items()}
                pviews, images, _ = _targets(translator, displays, d.views, lv, initial, 0)["translated"]
                res = registrar.register(name, pviews, images, start, metric="NCC", seed=seed * 1000 + k)
                rows.append({"variant": d.seed, "level": lv, "trial": k, "status": res.status.name,
                             "confidence": float(res.confidence),
                             "start_mm": landmark_rms(initial[lv].landmarks_world(), gt.landmarks_world()),
                             "rms_mm": landmark_rms(res.landmarks_world, gt.landmarks_world())})
    held = [r for r in rows if r["level"] in ("T4", "T8", "L1")]
    train = [r for r in rows if r["level"] not in ("T4", "T8", "L1")]
    summary = {"shift_mm": shift_mm, "weights": os.environ.get("XDRR_TRANSLATOR_WEIGHTS", "shipped")}
    for key, rs in (("heldout", held), ("train", train)):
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
