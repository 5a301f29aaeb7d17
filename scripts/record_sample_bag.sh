#!/usr/bin/env bash
# Re-record the committed sample bag bags/sample_loop (a 1,500-step SYNTHETIC loop run)
# after a message definition changed: the whole graph with the default parameters,
# except a short budget. Needs a dataset and a decoder, e.g. those ./nl up made:
#   scripts/record_sample_bag.sh data/synthetic data/decoders/synthetic_passive_binary_without_001
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
DATASET="${1:?usage: $0 DATASET_DIR DECODER_ARTIFACT}"
DECODER="${2:?usage: $0 DATASET_DIR DECODER_ARTIFACT}"
OUT="$ROOT/bags/sample_loop"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
"$ROOT/.venv/bin/python" - "$ROOT/neuroloop_nodes/config/loop.yaml" "$tmp" "$DATASET" "$DECODER" <<'PY'
import sys, yaml
src, tmp, dataset, decoder = sys.argv[1:]
p = yaml.safe_load(open(src))
p["fnirs_replay"]["ros__parameters"]["dataset_dir"] = dataset
p["decoder"]["ros__parameters"]["artifact"] = decoder
p["learner"]["ros__parameters"].update({"run_dir": f"{tmp}/run", "total_steps": 1500, "eval.every_steps": 750,
                                        "eval.n_episodes": 5, "replay.capacity": 20000})
p["recorder"]["ros__parameters"]["output_dir"] = "bags/sample_loop"  # recorded in place: its metadata names it
yaml.safe_dump(p, open(f"{tmp}/params.yaml", "w"))
PY
# the committed bag is kept aside until the new one is complete
[[ -d "$OUT" ]] && mv "$OUT" "$tmp/previous"
cd "$ROOT"
if ! "$ROOT/nl" launch neuroloop_nodes loop params_file:="$tmp/params.yaml" > "$tmp/launch.log" 2>&1; then
  tail -40 "$tmp/launch.log"; rm -rf "$OUT"; [[ -d "$tmp/previous" ]] && mv "$tmp/previous" "$OUT"; exit 1
fi
"$ROOT/nl" bag info "$OUT"
