#!/usr/bin/env bash
# One run of the signal study (docs/results/signal/README.md): FetchPickAndPlace-v4, the default data
# (generator v2) decoded by the calibrated per-participant LDA, binary labels, 10 gradient steps every
# EVERY online episodes (updates per env step = 10 / (50 * EVERY)), to 0.9 eval success, one torch thread.
# Usage: [DATASET=dir] [TOTAL_STEPS=n] docs/results/signal/run.sh NAME SEED EVERY [--set KEY=VALUE ...]
# Results: runs/signal/NAME-sSEED/ (results.csv, injection.json, time.txt: wall and CPU seconds, machine.txt, cpu.txt)
set -euo pipefail
cd "$(dirname "$0")/../../.."
name=$1; seed=$2; every=$3; shift 3
out=runs/signal/$name-s$seed
mkdir -p "$out" runs/signal/cache
data=${DATASET:-data/synthetic}
PYTHONPATH=neuroloop_nodes .venv/bin/python -c "from neuroloop_nodes.agent.cpu import cpu_name; print(cpu_name())" > "$out/machine.txt"
PYTHONPATH=neuroloop_nodes .venv/bin/python -c "from neuroloop_nodes.agent.cpu import cpu_model; print(cpu_model())" > "$out/cpu.txt"
PYTHONPATH=neuroloop_nodes exec /usr/bin/time -f "wall_s %e user_s %U sys_s %S" -o "$out/time.txt" \
  .venv/bin/python -m neuroloop_nodes.loop.train_cli train --out "$out" --no-progress \
  --set total_steps="${TOTAL_STEPS:-1200000}" --set seed="$seed" --set torch_threads=1 \
  --set schedule.unit=episodes --set schedule.every="$every" --set schedule.gradient_steps=10 \
  --set eval.every_steps=5000 --set eval.stop_at_success=0.9 \
  --set demos.dataset_dir="$data" --set demos.task=passive --set demos.granularity=binary \
  --set demos.decoder=lda --set demos.fitting=calibrated \
  --set demos.cache_file="runs/signal/cache/demos-$(basename "$data")-binary-calibrated-lda-s$seed.pkl" \
  "$@" >"$out/log.txt" 2>&1
