"""A lab's XDF recording replayed by the real fnirs_replay node: its windows and its markers go out
over DDS, and the recorder's bag holds every one of them (read back with rosbags)."""

from __future__ import annotations

import signal
import time

import numpy as np
from rosbags.highlevel import AnyReader

from neuroloop_nodes.data.features import DEFAULT_SPEC, make_windows
from neuroloop_nodes.data.loader import load_dataset
from tests.ros.conftest import start_recorder
from tests.sources.xdf_writer import write_xdf


def test_xdf_recording_replays_its_windows_and_markers(start_node, small_dataset, tmp_path):
    s = load_dataset(small_dataset[0], "passive").sessions[0]
    keep = s.times < s.times[0] + 40.0  # 40 s of recording: about 190 windows
    t, v = s.times[keep], s.values[keep]
    write_xdf(tmp_path / "lab.xdf", [
        {"name": "Imagent", "type": "NIRS", "labels": list(DEFAULT_SPEC.channels),
         "times": t, "values": v, "clock_offset": 3.0},
        {"name": "Task", "type": "Markers", "times": [t[0] + 10.0, t[0] + 20.0], "values": ["start", "grasp"]}])
    expected = len(make_windows(t, v, stride=1))
    bag = tmp_path / "bag"
    rec = start_recorder(start_node, bag, "regex:=^/fnirs/")
    rep = start_node("fnirs_replay", "--ros-args", "-p", "source:=xdf", "-p", f"recording:={tmp_path / 'lab.xdf'}",
                     "-p", "participant:=lab007", "-p", "rate_factor:=20.0", "-p", "wait_for_nodes:=recorder",
                     "-p", "wait_for_subscribers_s:=20.0")
    rep.wait_for(r"replay finished: (\d+) windows", 60)
    time.sleep(2.0)  # the last messages reach the recorder
    assert rec.stop(signal.SIGINT) == 0, rec.output()
    assert rep.stop(signal.SIGINT) in (0, -2), rep.output()
    with AnyReader([bag]) as ar:
        got = {}
        for con, _, raw in ar.messages():
            got.setdefault(con.topic, []).append(ar.deserialize(raw, con.msgtype))
    assert len(got["/fnirs/windows"]) == expected, rep.output()
    assert [m.data for m in got["/fnirs/markers"]] == ["start", "grasp"]
    w = got["/fnirs/windows"][5]
    assert w.participant == "lab007" and w.n_samples == 21
    idx = [m.window_index for m in got["/fnirs/windows"]]
    assert idx == sorted(idx) and np.all(np.diff(idx) == 1)
