"""Player -> LSL -> window source, as real processes, inside a network namespace of their own.

The namespace holds only a loopback interface, so nothing LSL sends can leave the machine even
if a configuration were wrong; the configuration itself is checked on the host's interfaces by
benchmarks/lsl_network_check.py.
"""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from neuroloop_nodes.data.features import make_windows
from neuroloop_nodes.data.loader import load_dataset

pytest.importorskip("pylsl")

ROOT = Path(__file__).resolve().parents[2]


def _run_in_netns(prefix: list[str], script: str, timeout: float = 120) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "neuroloop_nodes"))
    env.pop("LSLAPICFG", None)
    cmd = prefix + ["sh", "-c", f'ip link set lo up && exec "{sys.executable}" -c "$0"', script]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)


CONSUMER = textwrap.dedent("""
    import json, os, subprocess, sys, time
    from neuroloop_nodes.sources.lsl import WindowSource
    args = json.loads(os.environ["NL_TEST_ARGS"])
    def player():
        return subprocess.Popen([sys.executable, "-m", "neuroloop_nodes.sources.lsl", "play", args["dataset"],
                                 "--participant", "001", "--interaction-task",
                                 "passive" if args["condition"] == "RW" else "active", "--rate-factor", "20",
                                 "--burst", "7", "--stream-name", args["name"], "--wait-for-consumer-s", "10"])
    p = player()
    src = WindowSource(name=args["name"], resolve_timeout_s=20)
    wins, restarted = [], False
    while True:
        wins += src.poll(0.2)
        if p.poll() is not None:
            if args.get("restart") and not restarted:
                time.sleep(3.0)  # the device disappears, then comes back
                p, restarted = player(), True
                continue
            wins += src.poll(1.0)
            break
    print(json.dumps({"end": [w.end_time for w in wins], "features": [w.features.tolist() for w in wins],
                      "segments": [w.segment for w in wins], "gaps": src.gaps, "samples": src.samples}))
""")


@pytest.fixture(scope="module")
def session(small_dataset):
    ds = load_dataset(small_dataset[0], "passive")
    s = next(s for s in ds.sessions if s.participant == "001")
    return small_dataset[0], s


def _consume(netns, dataset, condition, name, restart=False):
    os.environ["NL_TEST_ARGS"] = json.dumps({"dataset": str(dataset), "condition": condition, "name": name,
                                             "restart": restart})
    try:
        r = _run_in_netns(netns, CONSUMER)
    finally:
        os.environ.pop("NL_TEST_ARGS", None)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_lsl_windows_equal_the_offline_windows(session, netns):
    dataset, s = session
    off = make_windows(s.times, s.values, stride=5)
    got = _consume(netns, dataset, s.condition, "nl-test-equal")
    end, feat = np.array(got["end"]), np.array(got["features"])
    assert got["samples"] == len(s.times) and got["gaps"] == 0
    assert abs(len(end) - len(off)) <= 1 and len(off) > 20
    n = min(len(end), len(off))
    shift = end[:n] - off.end_time[:n]  # the LSL clock is the recording clock plus one constant
    assert np.ptp(shift) < 1e-4
    scale = off.features.std(axis=0) + 1e-12
    assert np.max(np.abs(feat[:n] - off.features[:n]) / scale) < 1e-2


def test_lsl_play_streams_an_xdf_recording(session, netns, tmp_path):
    from neuroloop_nodes.data.features import DEFAULT_SPEC
    from tests.sources.xdf_writer import write_xdf

    _, s = session
    write_xdf(tmp_path / "lab.xdf", [{"name": "Imagent", "type": "NIRS", "labels": list(DEFAULT_SPEC.channels),
                                      "times": s.times, "values": s.values, "clock_offset": 7.0}])
    off = make_windows(s.times, s.values, stride=5)
    got = _consume(netns, tmp_path / "lab.xdf", s.condition, "nl-test-xdf")
    end, feat = np.array(got["end"]), np.array(got["features"])
    assert got["samples"] == len(s.times) and got["gaps"] == 0
    assert abs(len(end) - len(off)) <= 1 and len(off) > 20
    n = min(len(end), len(off))
    scale = off.features.std(axis=0) + 1e-12
    assert np.max(np.abs(feat[:n] - off.features[:n]) / scale) < 1e-2


def test_player_restart_reconnects_and_no_window_spans_the_gap(session, netns):
    dataset, s = session
    got = _consume(netns, dataset, s.condition, "nl-test-restart", restart=True)
    off = make_windows(s.times, s.values, stride=5)
    assert got["gaps"] >= 1 and got["samples"] == 2 * len(s.times)  # reconnected: the second run arrived whole
    seg = np.array(got["segments"])
    assert set(seg.tolist()) >= {0, 1}
    assert abs(int(np.sum(seg == seg.max())) - len(off)) <= 1  # the new segment is cut like a fresh session


def test_wrong_stream_is_refused_with_what_it_offered(session, netns):
    dataset, s = session
    script = textwrap.dedent("""
        import subprocess, sys
        from neuroloop_nodes.data.features import FeatureSpec
        from neuroloop_nodes.sources.lsl import LslError, WindowSource
        p = subprocess.Popen([sys.executable, "-m", "neuroloop_nodes.sources.lsl", "play", sys.argv[1],
                              "--participant", "001", "--interaction-task", "passive" if sys.argv[2] == "RW" else "active",
                              "--rate-factor", "50", "--stream-name", "nl-test-wrong", "--wait-for-consumer-s", "10"])
        spec = FeatureSpec(channels=("a", "b"))
        try:
            WindowSource(name="nl-test-wrong", spec=spec, resolve_timeout_s=20)
        except LslError as e:
            print("REFUSED", e)
        try:
            WindowSource(name="nl-test-absent", resolve_timeout_s=1)
        except LslError as e:
            print("ABSENT", e)
        p.kill()
    """)
    env = dict(os.environ, PYTHONPATH=str(ROOT / "neuroloop_nodes"))
    r = subprocess.run(netns + ["sh", "-c", f'ip link set lo up && exec "{sys.executable}" -c "$0" "$1" "$2"',
                                 script, str(dataset), s.condition], capture_output=True, text=True, timeout=90, env=env)
    assert "REFUSED LSL stream 'nl-test-wrong' offers 8 channels" in r.stdout, r.stdout + r.stderr[-2000:]
    assert "expects 2 channels ['a', 'b']" in r.stdout
    assert "ABSENT no LSL stream named 'nl-test-absent'" in r.stdout


def test_doctor_lsl_lists_the_streams_and_says_which_match_the_decoder(session, netns, tmp_path):
    """`./nl doctor --lsl`: every visible stream with its type, channels and rate, checked against
    the decoder artifact's feature spec: the player's stream matches, a 2-channel EEG one does not."""
    from neuroloop_nodes.decoders.training import train_decoder_without

    dataset, s = session
    art = train_decoder_without(dataset, "passive", "binary", {"001"}, tmp_path / "lda", decoder="lda")
    other = textwrap.dedent("""
        import time
        from neuroloop_nodes.sources.lsl import _pylsl
        pylsl = _pylsl()
        info = pylsl.StreamInfo("nl-test-eeg", "EEG", 2, 100.0, "float32", "nl-test-eeg")
        outlet = pylsl.StreamOutlet(info)
        time.sleep(30)
    """)
    script = (f'ip link set lo up || exit 3; "{sys.executable}" -m neuroloop_nodes.sources.lsl play "$1" '
              f'--participant 001 --interaction-task {"passive" if s.condition == "RW" else "active"} --rate-factor 20 '
              f'--stream-name nl-test-doctor --wait-for-consumer-s 30 >/dev/null 2>&1 & '
              f'p1=$!; "{sys.executable}" -c "$2" >/dev/null 2>&1 & p2=$!; '
              f'sleep 2; "$3" doctor --lsl --decoder "$4" --wait 3; rc=$?; kill $p1 $p2; exit $rc')
    env = dict(os.environ, PYTHONPATH=str(ROOT / "neuroloop_nodes"))
    env.pop("LSLAPICFG", None)
    r = subprocess.run(netns + ["sh", "-c", script, "sh", str(dataset), other, str(ROOT / "nl"), str(art)],
                       capture_output=True, text=True, timeout=90, env=env)
    assert r.returncode == 0, r.stdout + r.stderr[-3000:]
    assert "lsl_api.cfg" in r.stdout  # the project's loopback configuration was used
    lines = {ln.split()[0]: ln for ln in r.stdout.splitlines() if ln.startswith("  ")}
    assert "type NIRS\t8 ch\tirregular" in lines["nl-test-doctor"] and lines["nl-test-doctor"].endswith("matches")
    assert "type EEG\t2 ch\t100 Hz" in lines["nl-test-eeg"] and "does not match" in lines["nl-test-eeg"]
    assert f"decoder {art}" in r.stdout
