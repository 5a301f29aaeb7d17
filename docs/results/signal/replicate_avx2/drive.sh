#!/usr/bin/env bash
# The signal_online preset seed by seed, the 4 arms of one seed two at a time (the tuned Baseline beside
# decoded, shuffled beside constant), so a stopped replicate holds whole seeds. Run it from a checkout of
# the replicate's commit (0169ae8) with .venv, under nohup; it resumes: finished trials are skipped.
#   SEEDS="3 4 5" docs/results/signal/replicate_avx2/drive.sh
# --only matches substrings, so "-s1" would take seeds 10-14 too: seed 1 comes after them.
cd "$(dirname "$0")/../../../.."
export PYTHONPATH=$PWD/neuroloop_nodes ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
log=${DRIVE_LOG:-runs/drive.log}
mkdir -p "$(dirname "$log")"
for s in ${SEEDS:-2 3 4 5 6 7 8 9 14 13 12 11 10 1}; do
  o=q_augmentation+constant+online
  t=continuous-passive-tau0-ft0-beta1-o602a45-s$s
  echo "$(date -u +%FT%TZ) seed $s start" >> "$log"
  marker=$(mktemp); touch "$marker"
  .venv/bin/python -m neuroloop_nodes.experiments.sweep_cli run --preset signal_online --workers 2 --no-report \
    --only baseline-passive-ft0-s$s --only $o-decoded-$t --only $o-shuffled-$t --only $o-constant-$t
  rc=$?
  # cpu.txt (agent.cpu.cpu_model's line: family, model, stepping) for the trials this machine finished:
  # 0169ae8 neither writes it nor has cpu_model, so it is read here from /proc/cpuinfo's first processor
  find runs/sweeps/signal_online/trials -mindepth 2 -maxdepth 2 -name time.txt -newer "$marker" | while read -r t; do
    awk -F'\t*: ' '/^model name/{m=$2} /^cpu family/{f=$2} /^model\t/{mo=$2} /^stepping/{s=$2} /^$/{exit}
      END{printf "%s, family %s model %s stepping %s\n", m, f, mo, s}' /proc/cpuinfo > "$(dirname "$t")/cpu.txt"
  done
  rm -f "$marker"
  echo "$(date -u +%FT%TZ) seed $s end rc=$rc" >> "$log"
done
