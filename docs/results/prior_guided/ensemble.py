# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Throw-away: Table III's validation trials (as wrong_initial.py with D = 0) on the mean of the shipped and the
prior-guided translators' middle channels (each in its own crop -> the crops are the same geometry: same size,
dilation, alignment)."""
import json
import sys

import numpy as np


def main():
    from xdrr_ros.evaluation.errors import landmark_rms, random_starts
    from xdrr_ros.evaluation.target_comparison import trial_config, trial_initial_models
    from xdrr_ros.geometry.pose import pose_vector_to_matrix
    from xdrr_ros.phantom.models import ct_vertebra_models
    from xdrr_ros.registration import VertebraRegistrar
    from xdrr_ros.translation import dataset as ds
    from xdrr_ros.translation.translator import Translator

    shipped, prior = Translator(), Translator(weights_dir="docs/results/prior_guided/weights")
    assert shipped.size == prior.size and shipped.dilation == prior.dilation and shipped.align == prior.align
    seed, trials = 0, 5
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
                start = gt.pose @ pose_vector_to_matrix(dv)
                initial = trial_initial_models(lv, start, d.models, templates, rng)
                pviews, images = [], {"shipped": [], "prior": []}
                for vname, view in d.views.items():
                    a = shipped.translate(displays[vname], vname, view, initial, labels=[lv])[lv]
                    b = prior.translate(displays[vname], vname, view, initial, labels=[lv])[lv]
                    assert np.allclose(a.a, b.a)
                    pviews.append(view.with_patch_transform(a.a, shipped.size, shipped.size))
                    images["shipped"].append(a.image[1])
                    images["prior"].append(b.image[1])
                targets = {"shipped": np.stack(images["shipped"]), "prior": np.stack(images["prior"])}
                targets["mean"] = 0.5 * (targets["shipped"] + targets["prior"])
                for t, img in targets.items():
                    res = registrar.register(name, pviews, img, start, metric="NCC", seed=seed * 1000 + k)
                    rows.append({"target": t, "level": lv, "variant": d.seed, "trial": k,
                                 "rms_mm": landmark_rms(res.landmarks_world, gt.landmarks_world()),
                                 "status": res.status.name})
    for t in ("shipped", "prior", "mean"):
        held = [r["rms_mm"] for r in rows if r["target"] == t and r["level"] in ("T4", "T8", "L1")]
        train = [r["rms_mm"] for r in rows if r["target"] == t and r["level"] not in ("T4", "T8", "L1")]
        print(f"{t:8s} held-out {np.mean(held):.2f} mm ({np.mean(np.array(held) < 2):.0%} < 2)  training "
              f"{np.mean(train):.2f} mm ({np.mean(np.array(train) < 2):.0%} < 2)", flush=True)
    json.dump(rows, open(sys.argv[1], "w"), indent=1)


if __name__ == "__main__":
    main()
