#!/bin/bash
# Copyright 2026 xdrr_ros authors. Apache-2.0.
# the shipped prior-guided recipe with a gradient-difference loss (needs gradient_loss.patch), both views at once
cd "$(git rev-parse --show-toplevel)"; OUT=${OUT:-/tmp/gradient_loss}; mkdir -p $OUT
for v in pa lat; do
  nohup tools/venv_exec.sh python -m xdrr_ros.cli train translator --view $v --ngf 16 --threads 1 --iterations 3000 \
    --gan-weight 0 --gradient-weight 200 --input-highpass 8 --prior-input --shift-mm 0 --strict-hold-out --no-progress \
    --out $OUT/run_grad_$v --export $OUT/w_grad/translator_$v.pt > $OUT/train_grad_$v.log 2>&1 &
done
