# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Throw-away (2026-12-22): the shipped weights' value L1 and gradient L1 (network units) on validation pairs at
training levels, to size the gradient term's weight. Needs `gradient_loss.patch` applied (`gradient_l1`)."""
import numpy as np
import torch
from xdrr_ros.phantom.models import ct_vertebra_models
from xdrr_ros.translation import dataset as ds
from xdrr_ros.translation.training import gradient_l1, to_network
from xdrr_ros.translation.translator import Translator

tr = Translator()
val = ds.load_variants(ds.VALIDATION_SEEDS, progress=False)
levels = [lv for lv in ct_vertebra_models() if lv not in ds.HELD_OUT_LEVELS]
for view in ("pa", "lat"):
    x, y, _ = ds.fixed_pairs(val, view, levels, 128, seed=0, unsupervised_levels=ds.HELD_OUT_LEVELS,
                             **tr.pair_settings(view))
    with torch.no_grad():
        fake = tr.generators[view](torch.from_numpy(np.ascontiguousarray(x[:32], np.float32)))
        target = torch.from_numpy(np.where(np.isnan(y[:32]), np.nan, to_network(np.nan_to_num(y[:32]))))
        l1 = (fake - torch.nan_to_num(target)).abs()[torch.isfinite(target)].mean()
        print(view, "L1", float(l1), "gradient L1", float(gradient_l1(fake, target)),
              "target's own mean |gradient|", float(gradient_l1(torch.zeros_like(target), target)))
