"""The live path as real processes: lsl_player -> LSL -> fnirs_replay (source: lsl) -> decoder -> learner.

Started by the graph launcher from loop_lsl.graph.yaml with config/lsl.yaml merged into the
parameters (what `NEUROLOOP_SOURCE=lsl ./nl up` does), inside a private network namespace (only
a loopback interface), so neither LSL nor DDS can leave the machine. The learner must apply
feedback decoded from the live windows to the online steps those windows name.
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess

import pytest
import yaml

from .conftest import REPO
from .graph import snirf_lsl_params

pytestmark = pytest.mark.ros
pytest.importorskip("pylsl")


def _snirf_device(tmp_path):
    """A lab's own device (issue 37): SNIRF sessions of a 3-pair haemoglobin montage in mol/L with stim, the
    map ./nl inspect writes, and an LDA decoder trained on five of the sessions (./nl decoders train
    --recordings); the sixth is the one streamed."""
    from neuroloop_nodes.data.inspect import main as inspect_main
    from neuroloop_nodes.decoders.decoder_cli import main as decoders_main
    from tests.sources.snirf_sessions import write_session

    files = []
    for p in range(3):
        for s in range(2):
            files.append(tmp_path / f"p{p}_s{s}.snirf")
            write_session(files[-1], "hb", seed=10 * p + s, subject=f"p{p}", seconds=200.0)
    cmap = tmp_path / "map.yaml"
    assert inspect_main([str(files[0]), "--map-template", str(cmap)]) == 0
    assert decoders_main(["train", "--recordings", *map(str, files[:-1]), "--channel-map", str(cmap), "--decoder",
                          "lda", "--granularity", "binary", "--label-delay-s", "4", "--out", str(tmp_path / "dec"), "-q"]) == 0
    return files[-1], cmap, tmp_path / "dec"


def test_live_lsl_windows_of_another_montage_reach_the_learner_as_feedback(ros_env, netns, tmp_path):
    """The whole live graph with a SNIRF recording of a montage other than fNIRS2RL's, in mol/L: played over
    LSL through its channel map, windowed in its montage, decoded by the decoder trained on its own sessions,
    applied by the learner to the online steps the windows name."""
    from rosbags.highlevel import AnyReader

    recording, cmap, decoder = _snirf_device(tmp_path)
    montage = list(yaml.safe_load(cmap.read_text())["channels"])
    params = snirf_lsl_params(tmp_path, recording, cmap, decoder)
    env = dict(ros_env)
    env.pop("LSLAPICFG", None)
    cmd = netns + ["sh", "-c", 'ip link set lo up && exec "$0" launch neuroloop_nodes loop_lsl "$1"',
                   str(REPO / "nl"), f"params_file:={params}"]
    log = tmp_path / "launch.log"
    with log.open("wb") as fh:
        p = subprocess.Popen(cmd, env=env, stdout=fh, stderr=subprocess.STDOUT, cwd=REPO, start_new_session=True)
        try:
            rc = p.wait(150)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGINT)
            p.wait(30)
            raise AssertionError(f"the live graph did not finish in 150 s:\n{log.read_text()[-6000:]}")
    out = log.read_text(errors="replace")
    assert rc == 0, out[-6000:]
    assert "Traceback" not in out, out[-6000:]
    assert "[fnirs_replay]" in out and "LSL stream 'nl-test-montage' open: 6 channels" in out, out[-4000:]

    # what was on the topics: every window is a live one; tagged ones name online episodes
    windows, episodes = {}, set()
    with AnyReader([tmp_path / "bag"]) as reader:
        for conn, _, raw in reader.messages():
            m = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/fnirs/windows":
                windows[int(m.window_index)] = m
            elif conn.topic == "/episodes":
                episodes.add(int(m.episode_id))
    assert len(windows) >= 10
    assert {int(w.source) for w in windows.values()} == {2}  # FnirsWindow.SOURCE_LIVE
    assert {tuple(w.channel_names) for w in windows.values()} == {tuple(montage)}
    assert {len(w.features) for w in windows.values()} == {6 * len(montage)}
    tagged = {i: w for i, w in windows.items() if w.episode_id >= 0}
    assert tagged and {int(w.episode_id) for w in tagged.values()} <= episodes

    # the learner applied their decoded feedback to exactly the online steps they name (and after)
    with (tmp_path / "run" / "feedback_applied.csv").open() as f:
        applied = list(csv.DictReader(f))
    online = [r for r in applied if r["source"] == "online"]
    assert len(online) >= 20, applied[:5]
    for r in online:
        w = tagged[int(r["window_index"])]
        assert int(r["episode_id"]) == w.episode_id and int(r["step"]) >= w.step_index


def test_a_missing_live_stream_is_named_and_stops_the_node(ros_env, netns):
    env = dict(ros_env)
    env.pop("LSLAPICFG", None)
    exe = REPO / "ros2_ws/install/neuroloop_nodes/lib/neuroloop_nodes/fnirs_replay"
    r = subprocess.run(netns + ["sh", "-c", 'ip link set lo up && exec "$0" --ros-args "$@"', str(exe),
                                "-p", "source:=lsl", "-p", "lsl_stream:=nl-test-absent", "-p", "wait_for_nodes:=''",
                                "-p", "lsl_resolve_timeout_s:=2.0"],
                       env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "parameter 'lsl_stream': no LSL stream named 'nl-test-absent' of type 'NIRS'" in r.stderr
    assert "lsl_resolve_timeout_s = 2 s" in r.stderr and "Traceback" not in r.stderr
