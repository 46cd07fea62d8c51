#!/bin/bash
# prior-guided translators, both views in parallel, one core each
cd /work/main
for v in pa lat; do
  nohup tools/venv_exec.sh python -m xdrr_ros.cli train translator --view $v --ngf 16 --threads 1 --iterations 3000 \
    --gan-weight 0 --input-highpass 8 --prior-input --shift-mm 0 --no-progress --out /work/runs/s12/run_prior_$v \
    --export /work/runs/s12/w_prior/translator_$v.pt > /work/runs/s12/train_prior_$v.log 2>&1 &
done
