# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Paper Table I: ground-truth vs translated DRR patches, per view and channel.

``xdrr evaluate translator --variants K --seed S --json OUT``. Cases: K phantom variants never used in
training or validation (:func:`xdrr_ros.translation.dataset.evaluation_seeds`), the phantom's standard
radiograph (what ``xdrr simulate`` and the demo produce), every complete level cropped about its body
centre moved by a seeded shift of up to 3 mm (an initial model's error). Split ``heldout``: the levels held
out of training (``HELD_OUT_LEVELS``); ``train``: the training levels (their anatomy on these variants is
still new to the network).

Measures per channel (superior, middle, inferior), mean +- SD over patches: SSIM (scikit-image
``structural_similarity`` with the Gaussian window of Wang et al. (sigma 1.5, population covariance) and
``data_range`` = ``DRR_SCALE_MM`` = 24 mm, the translator's output range), NCC, MSE of the images divided by
``DRR_SCALE_MM`` (so on [0, 1] images, like the paper's). The top-level fields of a split are the middle
channel's (the one registered). ``middle_leak_share``: the share of the predicted middle channel's sum that
falls outside the middle vertebra's ground-truth silhouette dilated by 2 px (structure separation).
``middle_position_gain`` (``_u``, ``_v``: per patch axis) / ``middle_position_error_px``
(:func:`position_fidelity`): does the predicted middle
vertebra move with the true one inside the crop (gain 1) or stay where the crop centre is (gain < 1)?
Timing: ``ms_per_patch`` (batch 1) and ``ms_per_patch_batched`` (all levels of a view at once), median of
repeated runs on this machine.
"""
from __future__ import annotations

import json
import pathlib
import time

import numpy as np

from .. import cli_args as check

CHANNELS = ("superior", "middle", "inferior")


def patch_scores(pred, truth, scale):
    """{channel: (ssim, ncc, mse)} of one (3, S, S) patch pair (mm)."""
    from skimage.metrics import structural_similarity

    from ..similarity import make_metric

    out = {}
    for c, name in enumerate(CHANNELS):
        p, t = pred[c] / scale, truth[c] / scale
        s = structural_similarity(t, p, data_range=1.0, gaussian_weights=True, sigma=1.5,
                                  use_sample_covariance=False)
        ncc = float(make_metric("NCC", t.astype(np.float32)).score(p[None].astype(np.float32))[0])
        out[name] = (float(s), ncc, float(((p - t) ** 2).mean()))
    return out


def middle_leak_share(pred_middle, truth_middle, dilate_px=2):
    """Share of the predicted middle channel's sum outside the dilated ground-truth silhouette."""
    import cv2

    sil = (np.asarray(truth_middle) > 1e-3).astype(np.uint8)
    sil = cv2.dilate(sil, np.ones((2 * dilate_px + 1, 2 * dilate_px + 1), np.uint8))
    p = np.maximum(np.asarray(pred_middle, float), 0.0)
    total = p.sum()
    return float(p[sil == 0].sum() / total) if total > 0 else 0.0


def centroid(image):
    """(u, v) intensity centroid (px) of a non-negative image."""
    w = np.maximum(np.asarray(image, float), 0.0)
    v, u = np.mgrid[:w.shape[0], :w.shape[1]]
    total = max(float(w.sum()), 1e-12)
    return np.array([(w * u).sum() / total, (w * v).sum() / total])


def _slope(p, t):
    """Least-squares slope of p on t, both about their means (pooled over the columns given)."""
    pc, tc = (p - p.mean(0)).ravel(), (t - t.mean(0)).ravel()
    return float(pc @ tc / max(float(tc @ tc), 1e-12))


def position_fidelity(pred_middles, truth_middles):
    """(gain, RMS error px, (gain u, gain v)): least-squares slope of the predicted middle channel's centroid
    on the ground truth's (u and v pooled, and per patch axis; upright crops: v along the vertebra's
    projected axis) and the RMS centroid distance. A gain of 1 follows the vertebra; a gain below 1 pulls it
    towards where the crop puts it (centre bias)."""
    p = np.array([centroid(m) for m in pred_middles])
    t = np.array([centroid(m) for m in truth_middles])
    per_axis = (_slope(p[:, :1], t[:, :1]), _slope(p[:, 1:], t[:, 1:]))
    return _slope(p, t), float(np.sqrt(((p - t) ** 2).sum(1).mean())), per_axis


def _summary(scores, leaks, pred_middles, truth_middles):
    out = {"n": len(scores), "channels": {}}
    for name in CHANNELS:
        arr = np.array([s[name] for s in scores])
        out["channels"][name] = {"ssim_mean": float(arr[:, 0].mean()), "ssim_sd": float(arr[:, 0].std()),
                                 "ncc_mean": float(arr[:, 1].mean()), "ncc_sd": float(arr[:, 1].std()),
                                 "mse_mean": float(arr[:, 2].mean())}
    out.update(out["channels"]["middle"])
    out["middle_leak_share"] = float(np.mean(leaks))
    gain, err, (gain_u, gain_v) = position_fidelity(pred_middles, truth_middles)
    out.update({"middle_position_gain": gain, "middle_position_error_px": err, "middle_position_gain_u": gain_u,
                "middle_position_gain_v": gain_v})
    return out


def time_translator(translator, view, inputs, repeats=20):
    """(ms per patch at batch 1, ms per patch batched) medians of the network alone for inputs (N, C, S, S)."""
    singles, batched = [], []
    translator.run_network(view, inputs[:1])
    for _ in range(repeats):
        t = time.perf_counter()
        translator.run_network(view, inputs[:1])
        singles.append(time.perf_counter() - t)
    for _ in range(max(3, repeats // 4)):
        t = time.perf_counter()
        translator.run_network(view, inputs)
        batched.append((time.perf_counter() - t) / len(inputs))
    return 1e3 * float(np.median(singles)), 1e3 * float(np.median(batched))


def run_translator_quality(variants=3, seed=0, progress=print, picture=None, views=("pa", "lat"), weights_dir=None,
                           validation=False):
    """The Table I document (see module doc); ``picture``: path of the Fig. 7/8-style picture."""
    from ..translation import dataset as ds
    from ..translation.training import DRR_SCALE_MM
    from ..translation.translator import Translator

    translator = Translator(views=tuple(views), weights_dir=weights_dir)
    data = ds.load_variants(ds.case_seeds(seed, variants, validation))
    levels = list(data[0].models)
    doc = {"experiment": "paper Table I: GT vs translated DRR patches", "seeds": [d.seed for d in data],
           "held_out_levels": list(ds.HELD_OUT_LEVELS), "ssim": "skimage structural_similarity, Gaussian "
           "window sigma 1.5, population covariance, data_range 1 on images / DRR_SCALE_MM",
           "drr_scale_mm": DRR_SCALE_MM, "weights": translator.metadata}
    examples = []
    for view in translator.generators:
        x, y, keys = ds.fixed_pairs(data, view, levels, translator.size, seed=seed,
                                    **translator.pair_settings(view))
        pred, _ = translator.run_network(view, x)
        doc[view] = {}
        for split in ("heldout", "train"):
            idx = [i for i, (_, lv) in enumerate(keys) if (lv in ds.HELD_OUT_LEVELS) == (split == "heldout")]
            scores = [patch_scores(pred[i], y[i], DRR_SCALE_MM) for i in idx]
            leaks = [middle_leak_share(pred[i, 1], y[i, 1]) for i in idx]
            doc[view][split] = _summary(scores, leaks, pred[idx, 1], y[idx, 1])
            progress(f"{view} {split:>7}: middle SSIM {doc[view][split]['ssim_mean']:.3f} +- "
                     f"{doc[view][split]['ssim_sd']:.3f}  NCC {doc[view][split]['ncc_mean']:.3f}  "
                     f"leak {doc[view][split]['middle_leak_share']:.3f}  (n={len(idx)})")
        ms1, msb = time_translator(translator, view, x)
        doc[view]["ms_per_patch"], doc[view]["ms_per_patch_batched"] = ms1, msb
        examples += [(view, keys[i], x[i, 0], pred[i], y[i]) for i, (s, lv) in enumerate(keys)
                     if lv in ds.HELD_OUT_LEVELS and s == data[0].seed]
    doc["ms_per_patch"] = max(doc[v]["ms_per_patch"] for v in translator.generators)
    doc["ms_per_patch_batched"] = max(doc[v]["ms_per_patch_batched"] for v in translator.generators)
    if picture:
        translation_picture(examples, picture, DRR_SCALE_MM)
    return doc


def translation_picture(examples, path, scale):
    """Paper Fig. 7/8 style: per row X-ray patch | prediction (RGB = sup/mid/inf) | ground truth |
    |prediction - truth| of the middle channel."""
    import cv2

    rows = []
    for view, (seed, lv), x, pred, truth in examples:
        xr = (x - x.min()) / max(float(np.ptp(x)), 1e-6)
        tiles = [np.repeat(xr[..., None], 3, -1), np.moveaxis(pred[::-1], 0, -1) / (0.5 * scale),
                 np.moveaxis(truth[::-1], 0, -1) / (0.5 * scale),
                 np.repeat((np.abs(pred[1] - truth[1]) / (0.25 * scale))[..., None], 3, -1)]
        row = (255 * np.clip(np.hstack(tiles), 0, 1)).astype(np.uint8)
        cv2.putText(row, f"{view} {lv} (variant {seed})", (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                    (255, 255, 255), 1, cv2.LINE_AA)
        rows.append(row)
    pathlib.Path(path).parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), np.vstack(rows))


def add_arguments(parser):
    parser.add_argument("--variants", type=check.integer(1, 100), default=3,
                        help="held-out phantom variants (default 3)")
    parser.add_argument("--seed", type=check.integer(0, 2 ** 32 - 1), default=0,
                        help="evaluation seed: picks the variants (default 0)")
    parser.add_argument("--views", type=check.choice_list(("pa", "lat")), default="pa,lat",
                        help="comma-separated views to evaluate (default pa,lat)")
    parser.add_argument("--weights-dir", type=check.input_path("dir"),
                        help="translator weights folder (default: the shipped weights)")
    check.add_validation_flag(parser)
    parser.add_argument("--json", type=check.output_file, required=True,
                        help="output JSON path (a picture is written beside it)")


def run(args):
    check.check_validation_variants(args)
    out = pathlib.Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    views = [v.strip() for v in args.views.split(",") if v.strip()]
    doc = run_translator_quality(args.variants, args.seed, picture=out.with_suffix(".examples.png"), views=views,
                                 weights_dir=args.weights_dir, validation=args.validation)
    out.write_text(json.dumps(doc, indent=1))
    print(f"wrote {out} and {out.with_suffix('.examples.png')}")
    return 0
