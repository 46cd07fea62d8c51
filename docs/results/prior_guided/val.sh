#!/bin/bash
# Copyright 2026 xdrr_ros authors. Apache-2.0.
# validation Table III (+ Table I) of a weights folder ($1, or "shipped"), output prefix $2
cd "$(git rev-parse --show-toplevel)"; OUT=${OUT:-/tmp/prior_guided}; mkdir -p $OUT
W=$1; P=$2
if [ "$W" != shipped ]; then export XDRR_TRANSLATOR_WEIGHTS=$W; WD="--weights-dir $W"; else WD=""; fi
tools/venv_exec.sh python -m xdrr_ros.cli evaluate target --validation --variants 2 --trials 5 --metrics NCC,NCC_GRAD \
  --targets translated,xray --levels T4,T8,L1,T6,T10,T12 --json $OUT/${P}_t3.json > $OUT/${P}_t3.log 2>&1
tools/venv_exec.sh python -m xdrr_ros.cli evaluate translator --validation --variants 2 $WD --json $OUT/${P}_t1.json > $OUT/${P}_t1.log 2>&1
