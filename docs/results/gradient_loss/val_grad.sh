#!/bin/bash
# Copyright 2026 xdrr_ros authors. Apache-2.0.
# validation pipeline, Table III and Table I of the gradient-loss weights (W), JSON under out/grad/
cd "$(git rev-parse --show-toplevel)"; W=${W:-/tmp/gradient_loss/w_grad}; mkdir -p out/grad; export XDRR_TRANSLATOR_WEIGHTS=$W
tools/venv_exec.sh python -m xdrr_ros.cli evaluate pipeline --validation --variants 2 --xray-weight 2 --json out/grad/pipeline_validation_grad.json > out/grad/pv_grad.log 2>&1
tools/venv_exec.sh python -m xdrr_ros.cli evaluate target --validation --variants 2 --trials 5 --metrics NCC --targets translated,combined --xray-weight 2 --levels T4,T8,L1,T6,T10,T12 --json out/grad/table3_validation_grad.json > out/grad/t3_grad.log 2>&1
tools/venv_exec.sh python -m xdrr_ros.cli evaluate translator --validation --variants 2 --weights-dir $W --json out/grad/table1_validation_grad.json > out/grad/t1_grad.log 2>&1
echo done > out/grad/val_done
