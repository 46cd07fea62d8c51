#!/bin/bash
# Copyright 2026 xdrr_ros authors. Apache-2.0.
# Validation (variants 200-201) Table III, pipeline and Table I of the 32-variant weights (W), JSON beside this file.
cd "$(git rev-parse --show-toplevel)"; W=${W:-/work/runs/s21/w_v32}; D=docs/results/train_variants32
export XDRR_TRANSLATOR_WEIGHTS=$W
tools/venv_exec.sh python -m xdrr_ros.cli evaluate target --validation --variants 2 --trials 5 --metrics NCC --targets translated,combined --xray-weight 2 --levels T4,T8,L1,T6,T10,T12 --json $D/table3_validation_v32.json > /tmp/v32_t3.log 2>&1
tools/venv_exec.sh python -m xdrr_ros.cli evaluate pipeline --validation --variants 2 --xray-weight 2 --json $D/pipeline_validation_v32.json > /tmp/v32_pv.log 2>&1
tools/venv_exec.sh python -m xdrr_ros.cli evaluate translator --validation --variants 2 --weights-dir $W --json $D/table1_validation_v32.json > /tmp/v32_t1.log 2>&1
