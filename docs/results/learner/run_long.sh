#!/usr/bin/env bash
# Baseline vs Q-Augmentation (continuous), synthetic passive data, 500k env steps each, paper schedule.
# Usage (repo root): SEEDS="0 1" docs/results/learner/run_long.sh     logs/runs under runs/learner/
# Needs the synthetic dataset:  python -m neuroloop_nodes.decoders.decoder_cli generate runs/learner/synth_full --seed 0
set -euo pipefail
export PYTHONPATH=neuroloop_nodes OMP_NUM_THREADS=1
PY=${PY:-.venv/bin/python}
CFG=docs/results/learner/passive_paper_schedule.yaml
for seed in ${SEEDS:-0}; do
  for cond in baseline q_augmentation; do
    $PY -m neuroloop_nodes.loop.train_cli train --config $CFG --out runs/learner/long_${cond}_s${seed} --resume \
        --set augmentation.condition=$cond --set seed=$seed --no-progress \
        --set demos.cache_file=runs/learner/demos_passive_continuous_s${seed}.pkl
  done
done
$PY docs/results/learner/plot_long.py
