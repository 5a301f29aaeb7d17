#!/usr/bin/env bash
# NeuroLoop's front door.
#   ./nl up [launch args]   set up (idempotent), then run the loop graph with defaults
#                           (NEUROLOOP_SOURCE=lsl ./nl up: the live path, the session streamed over LSL)
#   ./nl test [pytest args] set up (idempotent), then run the test suite
#   ./nl run PKG EXE [args] like `ros2 run`   (needs a set-up workspace)
#   ./nl launch PKG GRAPH   like `ros2 launch` (needs a set-up workspace)
#   ./nl doctor [--lsl]     exchange every message type between two processes; --lsl: the LSL
#                           streams visible here, checked against the decoder's feature spec
#   ./nl bag info|play|recover BAG   like `ros2 bag`: inspect, replay, complete a cut-off bag
#   ./nl topic list|echo T|hz T, ./nl node list   like `ros2 topic` / `ros2 node` on a running graph
#   ./nl report RUN_DIR     write RUN_DIR/report.html (one self-contained page: curves, decoding, video)
#   ./nl inspect FILE [--map-template MAP.yaml]   what a .snirf / .xdf file or a dataset holds; a channel map
#   ./nl decoders|learn|sweep ARGS   the ROS-free tools (data+decoders, trainer, experiments)
#   ./nl lsl list | play DATASET     LSL streams visible here; stream a recorded session (loopback only)
#   ./nl setup              only the set-up
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VENV="${NEUROLOOP_VENV:-$ROOT/.venv}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
if [[ "$ROS_AUTOMATIC_DISCOVERY_RANGE" != LOCALHOST ]]; then
  echo "nl: refusing ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE here; traffic must stay on loopback" >&2
  exit 2
fi
export ROS_LOG_DIR="${ROS_LOG_DIR:-$ROOT/ros2_ws/log/ros}"

activate() {
  if [[ ! -f "$ROOT/ros2_ws/install/setup.bash" || ! -x "$VENV/bin/python" ]]; then
    echo "nl: NeuroLoop is not built here; run: scripts/setup.sh (or ./nl setup)" >&2
    exit 1
  fi
  set +u
  # shellcheck disable=SC1091
  source "$ROOT/ros2_ws/install/setup.bash"
  set -u
}

cmd="${1:-help}"; shift || true
case "$cmd" in
  setup) exec "$ROOT/scripts/setup.sh" ;;
  up)
    if [[ "${1:-}" == -h || "${1:-}" == --help ]]; then  # before any set-up or data preparation
      cat <<'USAGE'
usage: ./nl up [name:=value ...]
  Set up (idempotent), prepare the default data and decoder once (data/), run the loop graph to 0.9
  (runs/loop_<stamp>, bags/run_<stamp>) and write its report page. name:=value pairs go to the launch.
  NEUROLOOP_PARAMS=FILE      the run's parameters (default neuroloop_nodes/config/loop.yaml)
  NEUROLOOP_SOURCE=lsl       the live path: the session streamed over LSL
  NEUROLOOP_GRAPH=NAME       another graph (neuroloop_nodes/launch/NAME.graph.yaml), e.g. loop_2sims
  NEUROLOOP_DATASET, NEUROLOOP_DECODER, NEUROLOOP_RECORDING, NEUROLOOP_CHANNEL_MAP: your own inputs
USAGE
      exit 0
    fi
    "$ROOT/scripts/setup.sh"; activate
    cd "$ROOT"
    stamp="$(date +%Y%m%d_%H%M%S)"
    run="runs/loop_$stamp"
    graph=loop overlay=()
    case "${NEUROLOOP_SOURCE:-dataset}" in
      dataset) [[ -z "${NEUROLOOP_GRAPH:-}" ]] && graph="$("$VENV/bin/python" -m neuroloop_nodes.tools.sims)" ;;
      lsl) graph=loop_lsl overlay=(--overlay neuroloop_nodes/config/lsl.yaml) ;;
      *) echo "nl: NEUROLOOP_SOURCE must be dataset or lsl, got '$NEUROLOOP_SOURCE'" >&2; exit 2 ;;
    esac
    graph="${NEUROLOOP_GRAPH:-$graph}"  # e.g. loop_2sims (neuroloop_nodes/launch/*.graph.yaml)
    params="$("$VENV/bin/python" -m neuroloop_nodes.tools.prepare \
      --params "${NEUROLOOP_PARAMS:-neuroloop_nodes/config/loop.yaml}" ${overlay[@]+"${overlay[@]}"} --work data \
      ${NEUROLOOP_DATASET:+--dataset "$NEUROLOOP_DATASET"} ${NEUROLOOP_DECODER:+--decoder "$NEUROLOOP_DECODER"} \
      ${NEUROLOOP_RECORDING:+--recording "$NEUROLOOP_RECORDING"} ${NEUROLOOP_CHANNEL_MAP:+--channel-map "$NEUROLOOP_CHANNEL_MAP"} \
      --run-dir "$run" --bag-dir "bags/run_$stamp" --out "$run/params.yaml" | tail -n 1)"
    # The LSL source: liblsl binds its outlet to every interface, so the graph runs in a network
    # namespace of its own (loopback only) unless the user exposes it on purpose.
    private=("$VENV/bin/python" -m neuroloop_nodes.loopback private --)
    if [[ "$graph" == loop_lsl* && "${NEUROLOOP_LSL_EXPOSE:-0}" == 1 ]]; then
      echo "nl: WARNING NEUROLOOP_LSL_EXPOSE=1: the LSL player's outlet listens on every interface (TCP and UDP, port 16572 and up): the fNIRS stream can be read from the network" >&2
      private=()
    elif [[ "$graph" != loop_lsl* ]]; then
      private=()
    fi
    set +e
    ${private[@]+"${private[@]}"} "$VENV/bin/python" -m neuroloop_nodes.tools.nl_cli launch --log-dir "$run/logs" neuroloop_nodes "$graph" \
      params_file:="$ROOT/$params" "$@"
    rc=$?
    set -e
    echo "nl: run $run (summary: $run/summary.md, curve: $run/learning_curve.png, node logs: $run/logs), bag bags/run_$stamp"
    if [[ -d "$run" ]]; then
      if page="$("$VENV/bin/python" -m neuroloop_nodes.report.page "$run" --bag "bags/run_$stamp" | tail -n 1)"; then
        echo "nl: report $page"
      else
        echo "nl: could not write the report page (rerun: ./nl report $run)" >&2
      fi
    fi
    exit $rc ;;
  test)
    "$ROOT/scripts/setup.sh"; activate
    export ROS_PYTHON_CHECK_FIELDS=1
    cd "$ROOT"
    # Both cores (pytest-xdist), a test file per worker so a module's fixtures (a whole graph run)
    # are made once; NEUROLOOP_TEST_WORKERS=0 (or -n / -p no:xdist among the arguments) runs it serially.
    par=(-n "${NEUROLOOP_TEST_WORKERS:-auto}" --dist loadfile)
    for a in "$@"; do case "$a" in -n|-n*|--numprocesses*|no:xdist) par=() ;; esac; done
    [[ "${NEUROLOOP_TEST_WORKERS:-}" == 0 ]] && par=()
    set +e
    "$VENV/bin/python" -m pytest ${par[@]+"${par[@]}"} "$@"
    rc=$?
    set -e
    if [[ $rc == 5 ]]; then echo "nl: pytest collected no tests: that is a failure" >&2; exit 1; fi
    exit $rc ;;
  run|launch|doctor|bag|topic|node)
    activate
    exec "$VENV/bin/python" -m neuroloop_nodes.tools.nl_cli "$cmd" "$@" ;;
  lsl)
    activate
    cd "$ROOT"
    exec "$VENV/bin/python" -m neuroloop_nodes.sources.lsl "$@" ;;
  report)
    activate
    exec "$VENV/bin/python" -m neuroloop_nodes.report.page "$@" ;;
  inspect)
    activate
    exec "$VENV/bin/python" -m neuroloop_nodes.data.inspect "$@" ;;
  decoders|learn|sweep)
    activate
    cd "$ROOT"
    mod=$(case "$cmd" in decoders) echo decoders.decoder_cli ;; learn) echo loop.train_cli ;; sweep) echo experiments.sweep_cli ;; esac)
    # a decoder fitted on calibration sessions watching the robot needs the sim and the participant (a layer up)
    if [[ "$cmd" == decoders && "${1:-}" == calibrate ]]; then shift; mod=sources.calibration; fi
    exec "$VENV/bin/python" -m "neuroloop_nodes.$mod" "$@" ;;
  help|-h|--help) awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0" ;;
  *) echo "nl: unknown command '$cmd' (try ./nl help)" >&2; exit 2 ;;
esac
