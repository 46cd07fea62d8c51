# Copyright 2026 xdrr_ros authors. Apache-2.0.
r"""The prior-guided translator with its training priors displaced by U[-10, 10] mm (not +-5 mm) per axis, the
rotations as before; arguments as ``xdrr train translator``. Used 2026-12-22 (README of this folder):

    for v in pa lat; do tools/venv_exec.sh python docs/results/prior_guided/train_wide.py --view $v --ngf 16 \\
      --threads 1 --iterations 3000 --gan-weight 0 --input-highpass 8 --prior-input --shift-mm 0 --strict-hold-out \\
      --no-progress --out $OUT/run_wide_$v --export $OUT/w_wide/translator_$v.pt & done
"""
import functools
import sys

import xdrr_ros.translation.dataset as dataset
import xdrr_ros.translation.prior as prior

if __name__ == "__main__":
    dataset.displaced_prior = functools.partial(prior.displaced_prior, shift_mm=10.0)
    prior.PRIOR_SHIFT_MM = 10.0          # recorded in the weights' metadata as prior_shift_mm
    from xdrr_ros.cli import main

    sys.exit(main(["train", "translator"] + sys.argv[1:]))
