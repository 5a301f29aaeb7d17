#!/usr/bin/env bash
# Baseline vs Q-Augmentation (continuous), synthetic passive data, 500k env steps each, seed 0.
# Usage: docs/results/learner/run_long.sh   (from the repo root; logs under runs/learner/)
# Needs the synthetic dataset:  python -m neuroloop_nodes.decoders.cli generate runs/learner/synth_full --seed 0
set -euo pipefail
export PYTHONPATH=neuroloop_nodes OMP_NUM_THREADS=1
PY=${PY:-.venv/bin/python}
CFG=docs/results/learner/passive_paper_schedule.yaml
for cond in baseline q_augmentation; do
  $PY -m neuroloop_nodes.agent.cli train --config $CFG --out runs/learner/long_$cond --resume \
      --set augmentation.condition=$cond --no-progress
done
$PY docs/results/learner/plot_long.py
