#!/bin/bash
# Copyright 2026 xdrr_ros authors. Apache-2.0.
# the shipped prior-guided PA weights trained 3000 iterations more (learning rate back at 2e-4, new pair draws),
# then the validation pipeline, Table III and Table I with them (the shipped lat weights beside them)
cd "$(git rev-parse --show-toplevel)"; OUT=${OUT:-/tmp/pa_longer}; mkdir -p $OUT/init_pa $OUT/w out/pa_longer
tools/venv_exec.sh python -c "
import torch
b = torch.load('xdrr_ros/translation/weights/translator_pa.pt', map_location='cpu', weights_only=True)
torch.save({'g': {k: v.float() for k, v in b['state_dict'].items()}, 'iteration': 3000}, '$OUT/init_pa/best.pt')"
cp xdrr_ros/translation/weights/translator_lat.pt $OUT/w/
tools/venv_exec.sh python -m xdrr_ros.cli train translator --view pa --ngf 16 --threads 2 --iterations 3000 --seed 1 \
  --gan-weight 0 --input-highpass 8 --prior-input --shift-mm 0 --strict-hold-out --init-from $OUT/init_pa --no-progress \
  --out $OUT/run_pa_more --export $OUT/w/translator_pa.pt
export XDRR_TRANSLATOR_WEIGHTS=$OUT/w
tools/venv_exec.sh python -m xdrr_ros.cli evaluate pipeline --validation --variants 2 --xray-weight 2 --json out/pa_longer/pipeline_validation_more.json
tools/venv_exec.sh python -m xdrr_ros.cli evaluate target --validation --variants 2 --trials 5 --metrics NCC --targets translated,combined --xray-weight 2 --levels T4,T8,L1,T6,T10,T12 --json out/pa_longer/table3_validation_more.json
tools/venv_exec.sh python -m xdrr_ros.cli evaluate translator --validation --variants 2 --weights-dir $OUT/w --json out/pa_longer/table1_validation_more.json
