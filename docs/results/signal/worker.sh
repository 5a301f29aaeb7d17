#!/usr/bin/env bash
# Takes lines "NAME SEED EVERY [--set ...]" off the top of QUEUE (shared by several workers, under a
# lock) and runs each with run.sh until the queue is empty; start one worker per core:
#   docs/results/signal/worker.sh runs/signal/queue.txt & docs/results/signal/worker.sh runs/signal/queue.txt &
# RUN_SH=docs/results/live/run.sh: the live-loop study's runs instead (lines "NAME SEED ARM [--set ...]").
# A run whose results.csv already reached its end is skipped, so a restarted worker does not repeat it.
set -uo pipefail
cd "$(dirname "$0")/../../.."
queue=$1
while true; do
  line=$(flock "$queue.lock" bash -c 'l=$(grep -v "^\s*\(#\|$\)" "$0" | head -n 1); [ -n "$l" ] || exit 1;
    grep -vxF -- "$l" "$0" > "$0.tmp" || true; mv "$0.tmp" "$0"; echo "$l"' "$queue") || break
  read -r name seed every rest <<<"$line"
  echo "$(date -u +%FT%TZ) start $line" >> "$queue.log"
  # shellcheck disable=SC2086
  TOTAL_STEPS=${TOTAL_STEPS:-1200000} ${RUN_SH:-docs/results/signal/run.sh} "$name" "$seed" "$every" $rest
  echo "$(date -u +%FT%TZ) end rc=$? $line" >> "$queue.log"
done
