"""Recording and replay with real processes over DDS: recorder, kill -9, recover, bag_player."""

from __future__ import annotations

import json
import re
import signal
import sys
import time
from pathlib import Path

import pytest
import yaml
from mcap_ros2.reader import read_ros2_messages
from rosbags.highlevel import AnyReader

from neuroloop_nodes.recording.bag import BagWriter
from neuroloop_nodes.recording.reader import BagReader
from neuroloop_nodes.recording.recover import recover
from neuroloop_nodes.recording.metadata import read_metadata
from neuroloop_nodes.recording.msgdefs import MessageDefinitions
from neuroloop_nodes.recording.qos_profiles import QosSpec

from .conftest import INSTALL, REPO

pytestmark = pytest.mark.ros

HELPER = str(REPO / "tests" / "recording" / "ros_helpers.py")
PY = str(REPO / ".venv" / "bin" / "python")
KINDS = ["FnirsWindow", "NeuralFeedback", "Episode", "PolicyWeights", "LearnerStatus", "chatter"]
TYPE = {k: f"neuroloop_msgs/msg/{k}" for k in KINDS[:5]} | {"chatter": "std_msgs/msg/String"}
INDEX = {"FnirsWindow": "window_index", "NeuralFeedback": "window_index", "Episode": "episode_id",
         "PolicyWeights": "version", "LearnerStatus": "updates"}


def definitions() -> MessageDefinitions:
    return MessageDefinitions([INSTALL / "neuroloop_msgs", REPO / ".venv"])


def wait_until(pred, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = pred()
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def committed(bag: Path) -> int:
    try:
        return read_metadata(bag).message_count
    except (OSError, yaml.YAMLError, KeyError):
        return 0


def index_of(kind: str, msg) -> int:
    return int(msg.data.split()[-1]) if kind == "chatter" else int(getattr(msg, INDEX[kind]))


def test_recorder_records_every_type_and_two_readers_decode_it(start_node, tmp_path):
    bag = tmp_path / "run"
    rec = start_node("recorder", "--ros-args", "-p", f"output_dir:={bag}", "-p", "progress_period_s:=0.5",
                     "-p", "flush_interval_s:=0.2")
    rec.wait_for(r"ready", 30)
    pub = start_node("publisher", cmd=[PY, HELPER, "publish", "--prefix", "/rec", "--count", "20", "--rate", "200"])
    assert pub.wait(60) == 0, pub.output()
    wait_until(lambda: committed(bag) >= 120, 20, f"120 messages in metadata.yaml\n{rec.output()}")
    assert rec.stop(signal.SIGINT) == 0, rec.output()
    assert "Traceback" not in rec.output() and "bag finished" in rec.output()

    # rosbags: types from the embedded definitions; every value checked.
    with AnyReader([bag]) as ar:
        got = {}
        for con, ts, raw in ar.messages():
            got.setdefault(con.topic, []).append(ar.deserialize(raw, con.msgtype))
    assert {t: len(v) for t, v in got.items()} == {f"/rec/{k}": 20 for k in KINDS}
    for k in KINDS:
        assert [index_of(k, m) for m in got[f"/rec/{k}"]] == list(range(20)), k
    w = got["/rec/FnirsWindow"][7]
    assert w.participant == "002" and w.n_samples == 21 and len(w.samples) == 21 * 8
    assert w.channel_names[2] == "L_O_DSphi" and w.header.stamp.sec == 1726337742
    fb = got["/rec/NeuralFeedback"][0]
    assert fb.predicted_class == 2 and fb.confidence == 0.75 and list(fb.class_probabilities) == [0.125, 0.125, 0.75]
    ep = got["/rec/Episode"][3]
    assert ep.n_steps == 5 and len(ep.observations) == 6 * 25 and list(ep.successes) == [False] * 3 + [True] * 2
    assert got["/rec/PolicyWeights"][1].env_steps == 123456789012
    assert list(got["/rec/PolicyWeights"][1].parameters) == [i * 0.5 for i in range(8)]
    assert got["/rec/LearnerStatus"][0].augmentation == "q_augmentation"

    # mcap-ros2-support: from the MCAP's schemas alone.
    seen = {}
    for m in read_ros2_messages(str(bag / "run_0.mcap")):
        seen.setdefault(m.channel.topic, []).append(m)
        assert m.log_time_ns >= m.publish_time_ns > 0
    assert {t: len(v) for t, v in seen.items()} == {f"/rec/{k}": 20 for k in KINDS}
    for k in KINDS:
        assert [index_of(k, m.ros_msg) for m in seen[f"/rec/{k}"]] == list(range(20)), k
    assert seen["/rec/Episode"][3].ros_msg.participant == "007"
    assert seen["/rec/chatter"][19].ros_msg.data == "chatter 19"
    assert seen["/rec/FnirsWindow"][0].schema.name == "neuroloop_msgs/msg/FnirsWindow"

    # metadata.yaml: counts, QoS as offered by the publisher, hashes as the graph reports them.
    info = read_metadata(bag)
    assert info.version == 9 and info.ros_distro == "jazzy" and info.message_count == 120
    defs = definitions()
    for k in KINDS:
        t = info.topic(f"/rec/{k}")
        assert t.message_count == 20 and t.type == TYPE[k] and t.serialization_format == "cdr"
        assert t.type_description_hash == defs.type_hash(TYPE[k]), k
        (q,) = t.offered_qos_profiles
        assert q.reliability == ("best_effort" if k == "chatter" else "reliable")
        assert q.durability == ("transient_local" if k in ("PolicyWeights", "LearnerStatus") else "volatile")
        assert q.deadline_ns == 2**63 - 1  # the graph reports "infinite", stored as 9223372036 s 854775807 ns
    assert "neuroloop_recorder" in info.custom_data
    assert json.loads(info.custom_data["neuroloop_recorder"])["output_dir"] == str(bag)  # where the bag really is


def test_kill_9_recorder_leaves_a_readable_bag_and_recover_completes_it(start_node, tmp_path):
    bag = tmp_path / "crash"
    rec = start_node("recorder", "--ros-args", "-p", f"output_dir:={bag}", "-p", "chunk_size:=8192",
                     "-p", "flush_interval_s:=0.2", "-p", "metadata_interval_s:=0.1", "-p", "regex:=^/crash/")
    rec.wait_for(r"ready", 30)
    pub = start_node("publisher", cmd=[PY, HELPER, "publish", "--prefix", "/crash", "--count", "0", "--rate", "100"])
    pub.wait_for(r"matched", 30)
    wait_until(lambda: committed(bag) >= 300, 30, f"300 messages on disk\n{rec.output()}")
    rec.proc.send_signal(signal.SIGKILL)
    rec.proc.wait(10)
    sent = int(re.findall(r"sent (\d+)", pub.output())[-1])
    on_disk_meta = committed(bag)
    pub.stop(signal.SIGINT)

    # Without recovery: our streaming reader reads every intact chunk.
    scan = BagReader(bag).scan()
    assert not scan.complete
    assert scan.message_count >= on_disk_meta  # metadata.yaml never claims more than the file holds
    reliable = [k for k in KINDS if k != "chatter"]
    counts = {k: scan.topics[f"/crash/{k}"].message_count for k in reliable}
    # Lost: what arrived after the last finished chunk, at most flush_interval_s (+ scheduling slack) of data.
    lost = sent - min(counts.values())
    print(f"\nkill -9: sent {sent} per topic, on disk {counts}, metadata.yaml said {on_disk_meta}, "
          f"unfinished tail {scan.lost_bytes} bytes; lost {lost} per topic")
    assert 0 <= lost <= 100, (sent, counts)

    report = recover(bag)
    assert not report.was_complete and report.messages == scan.message_count
    assert {b.name for b in report.backups} == {"crash_0.mcap.orig", "metadata.yaml.orig"}  # nothing lost
    assert not report.lost_vs_metadata
    with AnyReader([bag]) as ar:
        got = {}
        for con, _ts, raw in ar.messages():
            got.setdefault(con.topic, []).append(index_of(con.topic.rsplit("/", 1)[1], ar.deserialize(raw, con.msgtype)))
    for k in reliable:  # a gap-free prefix of what was published
        assert got[f"/crash/{k}"] == list(range(counts[k])), k
    assert sum(1 for _ in read_ros2_messages(str(bag / "crash_0.mcap"))) == scan.message_count
    assert read_metadata(bag).message_count == scan.message_count and BagReader(bag).complete


def test_a_publisher_killed_9_leaves_the_recording_intact(start_node, tmp_path):
    bag = tmp_path / "pubcrash"
    rec = start_node("recorder", "--ros-args", "-p", f"output_dir:={bag}", "-p", "regex:=^/pc/",
                     "-p", "flush_interval_s:=0.1", "-p", "metadata_interval_s:=0.1")
    rec.wait_for(r"ready", 30)
    pub = start_node("publisher", cmd=[PY, HELPER, "publish", "--prefix", "/pc", "--count", "0", "--rate", "100"])
    pub.wait_for(r"matched", 30)
    wait_until(lambda: committed(bag) >= 120, 30, "120 messages on disk")
    pub.proc.send_signal(signal.SIGKILL)
    pub.proc.wait(10)
    sent = int(re.findall(r"sent (\d+)", pub.output())[-1])
    # The recorder does not care that its publisher died: what was sent still reaches the disk.
    reliable = [f"/pc/{k}" for k in KINDS[:5]]
    wait_until(lambda: min(read_metadata(bag).topic(t).message_count for t in reliable) >= sent - 2, 10,
               "the messages sent before the kill")
    assert rec.proc.poll() is None
    assert rec.stop(signal.SIGTERM) == 0, rec.output()
    assert BagReader(bag).complete
    with AnyReader([bag]) as ar:
        got = {}
        for con, _ts, raw in ar.messages():
            got.setdefault(con.topic, []).append(index_of(con.topic.rsplit("/", 1)[1], ar.deserialize(raw, con.msgtype)))
    for k in KINDS[:5]:
        n = len(got[f"/pc/{k}"])
        # +1: kill -9 can land after a publish and before its "sent" line is printed
        assert got[f"/pc/{k}"] == list(range(n)) and sent - 2 <= n <= sent + 1, (k, n, sent)


def test_bag_player_replays_byte_identical_messages(start_node, tmp_path):
    """A bag written from rosbags-serialised CDR is replayed (remapped) into a raw subscriber."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    sys.path.insert(0, str(REPO))
    from tests.recording.conftest import make_message

    defs = definitions()
    ts = get_typestore(Stores.ROS2_JAZZY)
    for name in ("neuroloop_msgs/msg/FnirsWindow", "neuroloop_msgs/msg/PolicyWeights"):
        ts.register(get_types_from_msg(defs.msg_text(name), name))
    bag = tmp_path / "src"
    w = BagWriter(bag, definitions=defs)
    reliable = QosSpec(history="unknown", depth=0, reliability="reliable", durability="volatile")
    w.add_topic("/src/windows", "neuroloop_msgs/msg/FnirsWindow", [reliable])
    w.add_topic("/src/weights", "neuroloop_msgs/msg/PolicyWeights", [reliable])
    sent = {"/dst/windows": [], "/src/weights": []}
    t0 = time.time_ns()

    def cdr(msg, name):  # as rclpy delivers it: rmw_fastrtps pads the payload to a multiple of 4 bytes
        b = bytes(ts.serialize_cdr(msg, name))
        return b + b"\0" * (-len(b) % 4)

    for i in range(50):
        b = cdr(make_message(ts, "neuroloop_msgs/msg/FnirsWindow", i), "neuroloop_msgs/msg/FnirsWindow")
        sent["/dst/windows"].append(b.hex())
        w.write("/src/windows", b, t0 + i * 10_000_000)  # 100 Hz for 0.5 s
        if i % 10 == 0:
            b = cdr(make_message(ts, "neuroloop_msgs/msg/PolicyWeights", i), "neuroloop_msgs/msg/PolicyWeights")
            sent["/src/weights"].append(b.hex())
            w.write("/src/weights", b, t0 + i * 10_000_000 + 1)
    w.close()
    out = tmp_path / "received.json"
    lis = start_node("listener", cmd=[PY, HELPER, "listen", "--topics", "/dst/windows,/src/weights",
                                      "--types", "/dst/windows=neuroloop_msgs/msg/FnirsWindow,"
                                                 "/src/weights=neuroloop_msgs/msg/PolicyWeights",
                                      "--expect", "55", "--out", str(out)])
    lis.wait_for("listening", 30)
    player = start_node("bag_player", "--ros-args", "-p", f"bag:={bag}", "-p", "rate:=2.0",
                        "-p", "remap:=/src/windows:=/dst/windows", "-p", "wait_for_subscribers:=1")
    assert player.wait(60) == 0, player.output()
    assert lis.wait(60) == 0, lis.output() + player.output()
    assert json.loads(out.read_text()) == sent
    played = float(re.search(r"played 55 messages in ([\d.]+) s", player.output()).group(1))
    assert played >= 0.24  # 0.49 s of recording at rate 2
    assert "Traceback" not in player.output()


def test_bag_player_as_fast_as_possible_replays_a_recording(start_node, tmp_path):
    """Record with the recorder, replay the bag at full speed with ``./nl bag play`` (its options are the
    player's parameters), record the replay: same bytes."""
    first, second = tmp_path / "first", tmp_path / "second"
    rec = start_node("recorder", "--ros-args", "-p", f"output_dir:={first}", "-p", "regex:=^/a/",
                     "-p", "flush_interval_s:=0.1")
    rec.wait_for("ready", 30)
    pub = start_node("publisher", cmd=[PY, HELPER, "publish", "--prefix", "/a", "--count", "30"])
    assert pub.wait(60) == 0, pub.output()
    wait_until(lambda: committed(first) >= 180, 20, "the first recording")
    assert rec.stop() == 0
    rec2 = start_node("recorder", "--ros-args", "-r", "__node:=recorder2", "-p", f"output_dir:={second}",
                      "-p", "regex:=^/b/", "-p", "flush_interval_s:=0.1")
    rec2.wait_for("ready", 30)
    player = start_node("bag_player", cmd=[PY, "-m", "neuroloop_nodes.tools.nl_cli", "bag", "play", str(first),
                                           "--rate", "0", "--topics", "/a/FnirsWindow,/a/PolicyWeights",
                                           "--remap", "/a/FnirsWindow:=/b/FnirsWindow,/a/PolicyWeights:=/b/PolicyWeights",
                                           "--wait-for-subscribers", "1", "--exit-when-done", "true"])
    # The second recorder subscribes once it sees the player's publishers; the player starts when
    # they match and waits for acknowledgements before it exits.
    assert player.wait(30) == 0, player.output()
    assert "'rate': 0.0" in player.output() and "'wait_for_subscribers': 1" in player.output()  # as given
    wait_until(lambda: committed(second) >= 60, 30, "the replayed messages")
    assert rec2.stop() == 0
    a = {}
    for m in BagReader(first).messages(["/a/FnirsWindow", "/a/PolicyWeights"]):
        a.setdefault(m.topic.replace("/a/", "/b/"), []).append(m.data)
    b = {}
    for m in BagReader(second).messages():
        b.setdefault(m.topic, []).append(m.data)
    assert a == b


def test_recorder_on_a_full_disk_closes_the_bag_says_why_and_exits_4(start_node, tmpfs):
    disk = tmpfs("3m")
    bag = disk / "full"
    rec = start_node("recorder", "--ros-args", "-p", f"output_dir:={bag}", "-p", "regex:=^/full/",
                     "-p", "disk_reserve_bytes:=524288", "-p", "chunk_size:=16384", "-p", "compression:=none",
                     "-p", "flush_interval_s:=0.2", "-p", "discovery_period_s:=0.1")
    rec.wait_for(r"ready", 30)
    pub = start_node("publisher", cmd=[PY, HELPER, "publish", "--prefix", "/full", "--count", "0", "--rate", "200"])
    pub.wait_for(r"matched", 30)
    assert rec.proc.wait(90) == 4, rec.output()
    out = rec.output()
    pub.stop(signal.SIGINT)
    assert re.search(rf"the disk holding {re.escape(str(bag))} is full: the bag was closed with the \d+ messages", out), out
    assert "exit code 4" in out and "Traceback" not in out

    info = read_metadata(bag)
    assert info.message_count > 100
    with AnyReader([bag]) as ar:
        got = {}
        for con, _, raw in ar.messages():
            got.setdefault(con.topic, []).append(index_of(con.topic.rsplit("/", 1)[-1], ar.deserialize(raw, con.msgtype)))
    assert sum(map(len, got.values())) == info.message_count
    for topic, idx in got.items():
        assert idx == sorted(idx) and len(set(idx)) == len(idx), topic  # in order, none twice
        assert len(idx) == info.topic(topic).message_count
    assert sum(1 for _ in read_ros2_messages(str(bag / "full_0.mcap"))) == info.message_count
