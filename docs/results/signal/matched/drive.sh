#!/usr/bin/env bash
# The signal_matched preset (issue 36), two seeds at a time, arm by arm in the order of PHASES, so a
# stopped study holds whole seeds of its first arms. Run it from a checkout of one fixed commit with
# .venv, under nohup, on one CPU model for every arm; it resumes (finished trials are skipped):
#   nohup docs/results/signal/matched/drive.sh > /dev/null 2>&1 &
#   PHASES="a" SEEDS="2 3" docs/results/signal/matched/drive.sh
# Phase a: the Baseline and decoded online feedback at 0.1 under the online centring, against the
# mean-matched controls shuffled_online and constant_matched; b: both at 0.2 and 0.05; c: the committed
# rule's decoded and constant_matched, episode_mean, oracle under both rules; d: the Baseline at 0.4 (its env
# steps to 0.9 kept falling from 0.1 to 0.2): its trial is not in 03a9bf4's preset; PHASES=d runs it from a later
# commit whose Baseline is that of 03a9bf4 (no Baseline code changed since).
cd "$(dirname "$0")/../../../.."
export PYTHONPATH=$PWD/neuroloop_nodes ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
log=${DRIVE_LOG:-runs/matched_drive.log}
mkdir -p "$(dirname "$log")"
on=oc4b1e9 committed=oc9bda8 u005=o4654ad u02=o8529ee b005=od737e1 b02=oc0d20a b04=o002346  # the trials' override hashes
arm() { echo "q_augmentation+constant+online-$1-continuous-passive-tau0-ft0-beta1-$2-s$3"; }
phase() {  # the --only arguments of phase $1 for seed $2
  case $1 in
    a) echo "baseline-passive-ft0-s$2 $(arm decoded $on $2) $(arm shuffled_online $on $2) $(arm constant_matched $on $2)" ;;
    b) echo "baseline-passive-ft0-$b02-s$2 $(arm decoded $u02 $2) baseline-passive-ft0-$b005-s$2 $(arm decoded $u005 $2)" ;;
    c) echo "$(arm decoded $committed $2) $(arm constant_matched $committed $2) $(arm episode_mean $on $2) $(arm oracle $on $2) $(arm oracle $committed $2)" ;;
    d) echo "baseline-passive-ft0-$b04-s$2" ;;
  esac
}
set -- ${SEEDS:-2 3 4 5 6 7 8 9 10 11}
seeds=("$@")
for p in ${PHASES:-a b c}; do
  for ((i = 0; i < ${#seeds[@]}; i += 2)); do
    pair="${seeds[i]} ${seeds[i+1]:-}"
    only=()
    for s in $pair; do for t in $(phase "$p" "$s"); do only+=(--only "$t"); done; done
    echo "$(date -u +%FT%TZ) phase $p seeds $pair start" >> "$log"
    .venv/bin/python -m neuroloop_nodes.experiments.sweep_cli run --preset signal_matched --workers 2 --no-report "${only[@]}"
    echo "$(date -u +%FT%TZ) phase $p seeds $pair end rc=$?" >> "$log"
  done
done
