# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Table III's validation trials (``wrong_initial.trials`` with D = 0) registered on the mean of the shipped
and the prior-guided translators' middle channels (each in its own crop: the same geometry, asserted).

usage: ensemble.py OUT.json
"""
import json
import sys

import numpy as np

from wrong_initial import HELD_OUT, trials


def main():
    from xdrr_ros.evaluation.errors import landmark_rms
    from xdrr_ros.translation.translator import Translator

    # the plain weights shipped until 2026-12-22, and the prior-guided ones shipped since
    shipped, prior = Translator(weights_dir="docs/results/plain_translator/weights"), Translator()
    assert shipped.size == prior.size and shipped.dilation == prior.dilation and shipped.align == prior.align
    rows = []
    for registrar, name, gt, start, initial, displays, views, k in trials():
        lv, pviews, images = gt.label, [], {"shipped": [], "prior": []}
        for vname, view in views.items():
            a = shipped.translate(displays[vname], vname, view, initial, labels=[lv])[lv]
            b = prior.translate(displays[vname], vname, view, initial, labels=[lv])[lv]
            assert np.allclose(a.a, b.a)
            pviews.append(view.with_patch_transform(a.a, shipped.size, shipped.size))
            images["shipped"].append(a.image[1])
            images["prior"].append(b.image[1])
        targets = {t: np.stack(v) for t, v in images.items()}
        targets["mean"] = 0.5 * (targets["shipped"] + targets["prior"])
        for t, img in targets.items():
            res = registrar.register(name, pviews, img, start, metric="NCC", seed=k)
            rows.append({"target": t, "level": lv, "variant": int(name.split("/")[0]), "trial": k,
                         "rms_mm": landmark_rms(res.landmarks_world, gt.landmarks_world()), "status": res.status.name})
    for t in ("shipped", "prior", "mean"):
        held = [r["rms_mm"] for r in rows if r["target"] == t and r["level"] in HELD_OUT]
        train = [r["rms_mm"] for r in rows if r["target"] == t and r["level"] not in HELD_OUT]
        print(f"{t:8s} held-out {np.mean(held):.2f} mm ({np.mean(np.array(held) < 2):.0%} < 2)  training "
              f"{np.mean(train):.2f} mm ({np.mean(np.array(train) < 2):.0%} < 2)", flush=True)
    json.dump(rows, open(sys.argv[1], "w"), indent=1)


if __name__ == "__main__":
    main()
