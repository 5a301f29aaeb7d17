#!/usr/bin/env bash
# Parity and bisection runs (ours): FetchPickAndPlace-v4, synthetic passive demonstrations,
# paper schedule, 500k env steps, one torch thread each.
# Usage: [DATASET=dir] docs/results/parity/run.sh NAME SEED GRANULARITY [--set KEY=VALUE ...]
# DATASET: default data/synthetic_v1, the generator-v1 data every run here before 2026-12-17 used
# (`./nl decoders generate data/synthetic_v1 --preset v1`); the v2 runs name theirs.
# Results: runs/parity/NAME-sSEED/results.csv (one row per evaluation).
set -euo pipefail
cd "$(dirname "$0")/../../.."
name=$1; seed=$2; gran=$3; shift 3
out=runs/parity/$name-s$seed
mkdir -p "$out" runs/parity/cache
tag=crossfit  # decoded demonstrations are cached per fitting mode (and decoder, when not the MLP)
for a in "$@"; do [[ "$a" == demos.fitting=* ]] && tag="${a#demos.fitting=}"; done
for a in "$@"; do [[ "$a" == demos.decoder=* && "$a" != demos.decoder=mlp ]] && dec="-${a#demos.decoder=}"; done
tag="$tag${dec:-}"
data=${DATASET:-data/synthetic_v1}
dname=$(basename "$data"); [ "$dname" = synthetic_v1 ] && dname=""  # v1 caches keep their names
PYTHONPATH=neuroloop_nodes exec .venv/bin/python -m neuroloop_nodes.loop.train_cli train --out "$out" --no-progress \
  --schedule paper --set total_steps="${TOTAL_STEPS:-500000}" --set seed="$seed" --set torch_threads=1 \
  --set demos.dataset_dir="$data" --set demos.task=passive --set demos.granularity="$gran" \
  --set demos.cache_file="runs/parity/cache/demos${dname:+-$dname}-$gran-$tag-s$seed.pkl" "$@" >"$out/log.txt" 2>&1
