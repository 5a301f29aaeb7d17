#!/usr/bin/env bash
# One run of the live-loop study (docs/results/live/README.md): the closed loop in one process
# (learn train --feedback ARM: neuroloop_nodes/loop/feedback.py) with ./nl up's learner settings (Q-Augmentation, 10 gradient
# steps every 4 online episodes = 0.05 per env step, the demonstrations of generator v3 decoded by the
# calibrated per-participant LDA), participant 001 simulated causally, to 0.9 eval success, one thread.
# Usage: [DATASET=dir] [DECODER=artifact] [GRANULARITY=binary|continuous] [PARTICIPANT=001]
#        docs/results/live/run.sh NAME SEED ARM [--set KEY=VALUE ...]
#   ARM: off | decoded | shuffled | oracle (the label control on online feedback only)
# Results: runs/live/NAME-sSEED/ (results.csv, closed_loop.json, injection.json, time.txt, machine.txt, cpu.txt)
set -euo pipefail
cd "$(dirname "$0")/../../.."
name=$1; seed=$2; arm=$3; shift 3
out=runs/live/$name-s$seed
mkdir -p "$out" runs/live/cache
data=${DATASET:-data/synthetic_v3}
gran=${GRANULARITY:-binary}
decoder=${DECODER:-data/decoders/synthetic_v3_passive_${gran}_calibrated30pct_lda_per_participant}
PYTHONPATH=neuroloop_nodes .venv/bin/python -c "from neuroloop_nodes.agent.cpu import cpu_name; print(cpu_name())" > "$out/machine.txt"
PYTHONPATH=neuroloop_nodes .venv/bin/python -c "from neuroloop_nodes.agent.cpu import cpu_model; print(cpu_model())" > "$out/cpu.txt"
PYTHONPATH=neuroloop_nodes exec /usr/bin/time -f "wall_s %e user_s %U sys_s %S" -o "$out/time.txt" \
  .venv/bin/python -m neuroloop_nodes.loop.train_cli train --feedback "$arm" --dataset "$data" --decoder "$decoder" \
  --participant "${PARTICIPANT:-001}" --out "$out" --no-progress \
  --set total_steps="${TOTAL_STEPS:-300000}" --set seed="$seed" --set torch_threads=1 \
  --set schedule.unit=episodes --set schedule.every=4 --set schedule.gradient_steps=10 \
  --set eval.every_steps=5000 --set eval.stop_at_success=0.9 \
  --set demos.dataset_dir="$data" --set demos.task=passive --set demos.granularity="$gran" \
  --set demos.decoder=lda --set demos.fitting=calibrated \
  --set demos.cache_file="runs/live/cache/demos-$(basename "$data")-$gran-calibrated-lda-s$seed.pkl" \
  --set augmentation.condition=q_augmentation --set augmentation.online_centre=true \
  "$@" >"$out/log.txt" 2>&1
