#!/usr/bin/env bash
# graph.sh TREE OUT DATA: replay DATA through the real decoder node (LDA trained at start) and record
# /fnirs/windows, /neural_feedback, /demonstrations: the graph's deterministic part, before vs after
set -uo pipefail
tree=$1; out=$2; data=$3
venv="$(cd "$(dirname "$0")/../../.." && pwd)/.venv"  # this checkout's
cd "$tree"
[ -e .venv ] || ln -s "$venv" .venv
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=$4
./nl setup > "$out.setup.log" 2>&1 || { echo "setup failed"; exit 1; }
rm -rf "$out"
./nl run neuroloop_nodes recorder --ros-args -p output_dir:=$out -p topics:=/fnirs/windows,/neural_feedback,/demonstrations > "$out.rec.log" 2>&1 &
rec=$!
./nl run neuroloop_nodes decoder --ros-args -p decoder:=lda -p granularity:=binary -p train_dataset:=$data > "$out.dec.log" 2>&1 &
dec=$!
sleep 5
./nl run neuroloop_nodes fnirs_replay --ros-args -p dataset_dir:=$data -p rate_factor:=0.0 -p participants:=001 -p wait_for_nodes:=decoder,recorder > "$out.rep.log" 2>&1
sleep 8
pkill -TERM -f "$tree/ros2_ws/install/neuroloop_nodes/lib/neuroloop_nodes/decoder"; sleep 3; pkill -TERM -f "$tree/ros2_ws/install/neuroloop_nodes/lib/neuroloop_nodes/recorder"; wait $rec
echo "rec rc=$?"
