#!/bin/bash
# Copyright 2026 xdrr_ros authors. Apache-2.0.
# The shipped translator recipe on 32 training variants (seeds 100-131) instead of 16, both views, one core each
# (the PA run first: it makes the 16 new variants' data, then the lateral one starts), weights under $OUT/w_v32.
cd "$(git rev-parse --show-toplevel)"; OUT=${OUT:-/work/runs/s21}; mkdir -p "$OUT"
for v in pa lat; do
  tools/venv_exec.sh python -m xdrr_ros.cli train translator --view $v --ngf 16 --threads 1 --iterations 3000 \
    --gan-weight 0 --input-highpass 8 --prior-input --shift-mm 0 --strict-hold-out --train-variants 32 --no-progress \
    --out "$OUT/run_v32_$v" --export "$OUT/w_v32/translator_$v.pt" > "$OUT/$v.log" 2>&1 &
  [ $v = pa ] && until [ -f "$OUT/run_v32_pa/checkpoint.pt" ]; do sleep 10; done
done
wait
