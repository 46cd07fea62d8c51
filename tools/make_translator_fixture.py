# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Write test/data/translator_heldout_patches.npz: held-out-level patch pairs of an evaluation variant.

    tools/venv_exec.sh python tools/make_translator_fixture.py

Per view: ``<view>_input`` (N, C, 128, 128) network inputs (the normalised X-ray patch, then for prior-guided
weights their prior channels) and ``<view>_target`` (N, 3, 128, 128)
ground-truth DRR patches (mm), float16, for the translator's held-out levels of evaluation variant
``evaluation_seeds(0, 1)`` (never a training or validation variant); prints the shipped weights' middle-channel
SSIM on them (the threshold in test/test_translation_weights.py sits below it).
"""
import pathlib

import numpy as np

from xdrr_ros.evaluation.translator_quality import patch_scores
from xdrr_ros.translation import dataset as ds
from xdrr_ros.translation.training import DRR_SCALE_MM
from xdrr_ros.translation.translator import Translator

OUT = pathlib.Path(__file__).resolve().parents[1] / "test" / "data" / "translator_heldout_patches.npz"


def main():
    translator = Translator()
    data = ds.load_variants(ds.evaluation_seeds(0, 1))
    arrays = {}
    for view in ("pa", "lat"):
        x, y, keys = ds.fixed_pairs(data, view, ds.HELD_OUT_LEVELS, translator.size, seed=0,
                                    **translator.pair_settings(view))
        pred, _ = translator.run_network(view, x)
        ssim = [patch_scores(p, t, DRR_SCALE_MM)["middle"][0] for p, t in zip(pred, y)]
        print(view, keys, "middle SSIM", np.round(ssim, 4))
        arrays[f"{view}_input"] = x.astype(np.float16)
        arrays[f"{view}_target"] = y.astype(np.float16)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(OUT, **arrays)
    print(f"wrote {OUT} ({OUT.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
