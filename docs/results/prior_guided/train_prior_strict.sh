#!/bin/bash
# Copyright 2026 xdrr_ros authors. Apache-2.0.
# prior-guided translators, both views in parallel, one core each
cd "$(git rev-parse --show-toplevel)"; OUT=${OUT:-/tmp/prior_guided}; mkdir -p $OUT
for v in pa lat; do
  nohup tools/venv_exec.sh python -m xdrr_ros.cli train translator --view $v --ngf 16 --threads 1 --iterations 3000 \
    --gan-weight 0 --input-highpass 8 --prior-input --shift-mm 0 --strict-hold-out --no-progress --out $OUT/run_prior_strict_$v \
    --export $OUT/w_prior_strict/translator_$v.pt > $OUT/train_prior_strict_$v.log 2>&1 &
done
