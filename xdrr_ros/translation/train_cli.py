# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr train translator --view pa|lat``: train one view's X-ray -> DRR translator on phantom variants.

Any CT with TotalSegmentator-style vertebra labels can be the phantom (``--ct CT.nii.gz --labels
MASK.nii.gz``; default the bundled CT). The run folder (``--out``, default under the cache dir) holds the
checkpoint: running the same command again resumes (a larger ``--iterations`` continues a finished run; the
learning rate then decays over the new second half). ``--export PATH`` (or ``--export package``) writes the
best generator as shipped weights with the split and the command in its metadata.
"""
from __future__ import annotations

import datetime
import shlex
import sys
from dataclasses import replace

from .. import cli_args as check
from .. import cache_dir


def add_arguments(parser):
    parser.add_argument("--view", required=True, choices=["pa", "lat"], help="which view's converter")
    parser.add_argument("--ct", type=check.input_path("file"), help="CT volume (NIfTI); default: the bundled CT")
    parser.add_argument("--labels", type=check.input_path("file"),
                        help="TotalSegmentator-style label volume (NIfTI) of --ct")
    parser.add_argument("--iterations", type=check.integer(1, 10_000_000), default=6000,
                        help="training iterations (default 6000)")
    parser.add_argument("--size", type=check.power_of_two(32, 1024), default=128,
                        help="patch side in pixels, a power of 2 (default 128)")
    parser.add_argument("--ngf", type=check.integer(1, 512), default=24, help="generator base width (default 24)")
    parser.add_argument("--ndf", type=check.integer(1, 512), default=32, help="discriminator base width (default 32)")
    parser.add_argument("--batch", type=check.integer(1, 1024), default=8, help="batch size (default 8)")
    parser.add_argument("--seed", type=check.integer(0, 2 ** 32 - 1), default=0,
                        help="seed of every random draw (default 0)")
    parser.add_argument("--threads", type=check.integer(0, 256), default=0, help="torch threads (default: all cores)")
    parser.add_argument("--shift-mm", type=check.real(0.0, 12.0), default=5.0,
                        help="crop-centre shift augmentation, +- mm (default 5, the paper's)")
    parser.add_argument("--context-shift-mm", type=check.real(0.0, 20.0), default=0.0,
                        help="move everything but the vertebrae (ribs, organs, soft tissue) by up to +- this "
                             "many mm per patch axis against the spine in training inputs, so that a level "
                             "cannot be placed by its surroundings (default 0: off)")
    parser.add_argument("--mirror", type=check.real(0.0, 1.0), default=0.0,
                        help="probability of mirroring a training pair left-right in the patch (default 0: off)")
    parser.add_argument("--elastic-px", type=check.real(0.0, 16.0), default=0.0,
                        help="RMS displacement (patch px) of a smooth random warp applied to each training pair, "
                             "input and target alike (default 0: off)")
    parser.add_argument("--input-highpass", type=check.real(0.0, 64.0), default=0.0, metavar="PX",
                        help="high-pass the network input: subtract its Gaussian blur of this sigma in patch pixels "
                             "before z-scoring, so the large-scale soft-tissue layout is gone (default 0: off)")
    parser.add_argument("--strict-hold-out", action="store_true",
                        help="the held-out levels carry no loss anywhere: not as the neighbour channel of an "
                             "adjacent pair nor as the background of a patch two levels away (default: they are "
                             "only never the middle vertebra of a training pair)")
    parser.add_argument("--prior-input", action="store_true",
                        help="prior-guided: the network also sees the mesh DRRs of the initial models (the levels' "
                             "mean shapes, displaced as the pipeline's initial solution is) of the three vertebrae "
                             "(xdrr_ros.translation.prior; default: the X-ray only)")
    parser.add_argument("--gan-weight", type=check.real(0.0, 1000.0), default=1.0,
                        help="adversarial loss weight (0: L1 only)")
    parser.add_argument("--init-from", type=check.input_path("dir"),
                        help="start the generator from this run folder's best.pt (fine-tuning)")
    parser.add_argument("--crop-alignment", choices=["vertebra", "image"], default="vertebra",
                        help="crops turned upright along the vertebra's projected axis (default) or image-aligned")
    parser.add_argument("--train-variants", type=check.integer(1, 100), default=16,
                        help="training variants: seeds 100 .. 100 + N - 1 (default 16)")
    parser.add_argument("--out", type=check.output_dir,
                        help="run folder (default: <cache>/translator_runs/<view>-<size>-<ngf>)")
    parser.add_argument("--export", type=_export_path,
                        help="write the best model as weights to PATH ('package': the shipped "
                             "weights of this install)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def _export_path(text):
    """``--export``: ``package`` or a weights file to write."""
    return text if text == "package" else check.output_file(text)


def _validate(args):
    if bool(args.ct) != bool(args.labels):
        raise check.UsageError("--ct and --labels go together")


def run(args):
    import torch

    from ..anatomy.labels import sort_cranial_to_caudal
    from . import dataset as ds
    from .prior import PRIOR_CHANNELS, PRIOR_ROTATION_DEG, PRIOR_SHIFT_MM
    from .training import TrainConfig, make_generator, train
    from .translator import export_weights, weights_path

    _validate(args)
    if args.ct:
        from ..phantom.ct import use_ct_files

        use_ct_files(args.ct, args.labels)
    config = TrainConfig(view=args.view, size=args.size, ngf=args.ngf, ndf=args.ndf, batch=args.batch,
                         iterations=args.iterations, seed=args.seed, threads=args.threads,
                         gan_weight=args.gan_weight, in_channels=1 + (PRIOR_CHANNELS if args.prior_input else 0))
    out = args.out or cache_dir() / "translator_runs" / f"{args.view}-{args.size}-{args.ngf}"
    seeds = ds.training_seeds(args.train_variants)
    progress = not args.no_progress
    train_data = ds.load_variants(seeds, progress=progress, context=args.context_shift_mm > 0)
    val_data = ds.load_variants(ds.VALIDATION_SEEDS, progress=progress)
    levels = sort_cranial_to_caudal(set().union(*(d.models for d in train_data)))
    train_levels = [lv for lv in levels if lv not in ds.HELD_OUT_LEVELS]
    augmentation = replace(ds.Augmentation(), shift_mm=args.shift_mm, mirror=args.mirror,
                           elastic_px=args.elastic_px)
    align = args.crop_alignment == "vertebra"
    unsupervised = ds.HELD_OUT_LEVELS if args.strict_hold_out else ()
    priors = None
    if args.prior_input:
        from ..phantom.models import ct_vertebra_models

        priors = ct_vertebra_models(levels)   # the levels' mean shapes: the undeformed CT
    sampler = ds.PairSampler(train_data, args.view, train_levels, args.size, augmentation, seed=args.seed,
                             render_threads=args.threads or None, align=align, context_shift_mm=args.context_shift_mm,
                             highpass_px=args.input_highpass, unsupervised_levels=unsupervised,
                             prior_templates=priors)
    val_x, val_y, _ = ds.fixed_pairs(val_data, args.view, train_levels, args.size, seed=args.seed, align=align,
                                     highpass_px=args.input_highpass, unsupervised_levels=unsupervised,
                                     prior_templates=priors)
    init = torch.load(f"{args.init_from}/best.pt", weights_only=False)["g"] if args.init_from else None
    run_dir, resumed_from = train(config, sampler, val_x, val_y, out, progress=progress, init_generator=init)
    print(f"run folder: {run_dir}")
    if args.export:
        best = torch.load(run_dir / "best.pt", weights_only=False)
        g = make_generator(config)
        g.load_state_dict(best["g"])
        path = weights_path(args.view) if args.export == "package" else args.export
        meta = {"patch_size": args.size, "dilation": 2.0, "ngf": args.ngf, "ndf": args.ndf,
                "train_seeds": list(seeds), "validation_seeds": list(ds.VALIDATION_SEEDS),
                "held_out_levels": list(ds.HELD_OUT_LEVELS), "train_levels": train_levels,
                "best_iteration": best["iteration"], "val_l1_mm": best["val_l1_mm"],
                "iterations": args.iterations, "gan_weight": args.gan_weight, "shift_mm": args.shift_mm,
                "context_shift_mm": args.context_shift_mm, "mirror": args.mirror,
                "elastic_px": args.elastic_px,
                "init_from": args.init_from, "crop_alignment": args.crop_alignment,
                "input_highpass_px": args.input_highpass, "unsupervised_levels": list(unsupervised),
                "prior_input": bool(args.prior_input),
                **({"prior_shift_mm": PRIOR_SHIFT_MM, "prior_rotation_deg": PRIOR_ROTATION_DEG}
                   if args.prior_input else {}),
                "resumed_from_iteration": resumed_from,
                "data_version": ds.DATA_VERSION,
                "ct": args.ct or "bundled (diffdrr 0.6.1 cxr.nii.gz)",
                "command": "xdrr " + " ".join(shlex.quote(a) for a in sys.argv[1:]),
                "trained": datetime.date.today().isoformat()}
        print(f"exported {export_weights(g, args.view, path, meta)}")
    return 0
