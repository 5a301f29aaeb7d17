"""The ROS-free recording core: definitions, QoS, metadata.yaml, writer, reader, recovery, playback."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
from rosbags.highlevel import AnyReader

from neuroloop_nodes.recording.bag import BagError, BagWriter
from neuroloop_nodes.recording.reader import BagReader
from neuroloop_nodes.recording.recover import recover
from neuroloop_nodes.recording.metadata import read_metadata
from neuroloop_nodes.recording.msgdefs import SEPARATOR, dependencies
from neuroloop_nodes.recording.player import Playback
from neuroloop_nodes.recording.player_config import parse_remaps
from neuroloop_nodes.recording.qos_profiles import QosSpec, adapt_offer, adapt_subscription, dump_profiles, load_profiles

from .conftest import PREFIXES, TYPES, make_message

RELIABLE = QosSpec(history="keep_last", depth=1000, reliability="reliable", durability="volatile")
LATCHED = QosSpec(history="keep_last", depth=1, reliability="reliable", durability="transient_local")
BEST_EFFORT = QosSpec(history="keep_last", depth=5, reliability="best_effort", durability="volatile")
QOS = {t: [LATCHED] if ("Policy" in t or "Status" in t) else [BEST_EFFORT] if "String" in t else [RELIABLE]
       for t in TYPES}


def topic_of(type_name: str) -> str:
    return "/t/" + type_name.split("/")[-1]


def write_bag(path, typestore, definitions, n=20, **kw):
    """n messages of every type, 1 ms apart; returns {topic: [cdr bytes]}."""
    sent = {}
    w = BagWriter(path, definitions=definitions, **kw)
    for t in TYPES:
        w.add_topic(topic_of(t), t, QOS[t])
    t0 = 1_700_000_000_000_000_000
    for i in range(n):
        for k, t in enumerate(TYPES):
            data = bytes(typestore.serialize_cdr(make_message(typestore, t, i), t))
            sent.setdefault(topic_of(t), []).append(data)
            w.write(topic_of(t), data, t0 + (i * len(TYPES) + k) * 1_000_000, t0 + i, sequence=i)
    return w, sent


def test_full_definition_is_the_msg_text_then_each_dependency_once(definitions):
    d = definitions.definition("neuroloop_msgs/msg/FnirsWindow")
    root = definitions.msg_text("neuroloop_msgs/msg/FnirsWindow")
    assert d.text.startswith(root.rstrip("\n") + "\n" + SEPARATOR + "\nMSG: ")
    blocks = d.text.split(SEPARATOR + "\n")[1:]
    # direct dependencies in sorted order, each once (Time is also Header's: not repeated)
    assert [b.splitlines()[0] for b in blocks] == ["MSG: builtin_interfaces/Time", "MSG: std_msgs/Header"]
    assert blocks[1].split("\n", 1)[1].rstrip() == definitions.msg_text("std_msgs/Header").rstrip()
    expected = json.loads((PREFIXES[0] / "share/neuroloop_msgs/msg/FnirsWindow.json").read_text())["type_hashes"][0]
    assert d.type_hash == expected["hash_string"] and d.type_hash.startswith("RIHS01_")
    # Same-package names, arrays, bounded strings and constants.
    text = "Point[] a\nstring<=5 b\nuint8 X=1\ngeometry_msgs/Pose c # comment\nstd_msgs/msg/Header h\n"
    assert dependencies(text, "geometry_msgs") == ["geometry_msgs/Point", "geometry_msgs/Pose", "std_msgs/Header"]
    assert definitions.definition("geometry_msgs/msg/PoseStamped").text.count("MSG: ") == 5


def test_qos_spellings_round_trip_and_adaptation():
    infinite = QosSpec(deadline_ns=2**63 - 1)
    d = infinite.to_dict()
    assert d["deadline"] == {"sec": 9223372036, "nsec": 854775807} and d["history"] == "keep_last"
    assert QosSpec.from_dict(d) == infinite
    v8 = {"history": 1, "depth": 3, "reliability": 2, "durability": 1, "deadline": {"sec": 0, "nsec": 5},
          "lifespan": {"sec": 1, "nsec": 0}, "liveliness": 1, "liveliness_lease_duration": {"sec": 0, "nsec": 0},
          "avoid_ros_namespace_conventions": False}
    q = QosSpec.from_dict(v8)
    assert (q.reliability, q.durability, q.depth, q.deadline_ns, q.lifespan_ns) == ("best_effort", "transient_local", 3, 5, 10**9)
    assert load_profiles(dump_profiles([RELIABLE, LATCHED])) == [RELIABLE, LATCHED]
    assert adapt_subscription([RELIABLE, LATCHED], 100).durability == "volatile"
    assert adapt_subscription([LATCHED], 100).durability == "transient_local"
    assert adapt_subscription([RELIABLE, BEST_EFFORT], 100).reliability == "best_effort"
    unknown = QosSpec(history="unknown", depth=0, durability="transient_local")
    assert adapt_offer([unknown], 77) == QosSpec(depth=77, durability="transient_local")
    with pytest.raises(ValueError, match="reliability"):
        QosSpec(reliability="sometimes")


def test_written_bag_is_read_by_three_readers_with_the_right_values(tmp_path, typestore, definitions):
    bag = tmp_path / "run"
    w, sent = write_bag(bag, typestore, definitions, n=20, chunk_size=4096)
    info = w.close()
    assert info.message_count == 120 and (bag / "run_0.mcap").is_file()

    # 1. our streaming reader: raw bytes identical, in order
    r = BagReader(bag)
    got = {}
    for m in r.messages():
        got.setdefault(m.topic, []).append(m.data)
    assert got == sent and r.complete and r.scan().chunks > 1

    # 2. mcap-ros2-support, from the embedded schemas only
    seen = {}
    for m in read_ros2_messages(str(bag / "run_0.mcap")):
        assert m.schema.encoding == "ros2msg" and m.channel.message_encoding == "cdr"
        seen.setdefault(m.channel.topic, []).append(m.ros_msg)
    assert [m.window_index for m in seen["/t/FnirsWindow"]] == list(range(20))
    assert seen["/t/FnirsWindow"][3].participant == "002"
    assert list(seen["/t/FnirsWindow"][3].samples) == [3.0, 6.0, 9.0, 12.0]
    assert seen["/t/FnirsWindow"][3].header.stamp.sec == 1726337745
    assert [m.version for m in seen["/t/PolicyWeights"]] == list(range(20))
    assert seen["/t/String"][7].data == "hello 7"
    assert seen["/t/NeuralFeedback"][5].confidence == 0.75

    # 3. rosbags, types built from the embedded definitions
    with AnyReader([bag]) as ar:
        counts = {}
        for con, _ts, raw in ar.messages():
            msg = ar.deserialize(raw, con.msgtype)
            counts[con.topic] = counts.get(con.topic, 0) + 1
            if con.topic == "/t/Episode":
                assert msg.episode_id == counts[con.topic] - 1
        assert counts == {topic_of(t): 20 for t in TYPES}
        qos = {c.topic: c.ext.offered_qos_profiles[0] for c in ar.connections}
        assert qos["/t/PolicyWeights"].durability.name == "TRANSIENT_LOCAL"
        assert qos["/t/String"].reliability.name == "BEST_EFFORT"

    # the MCAP container itself
    with open(bag / "run_0.mcap", "rb") as fh:
        reader = make_reader(fh)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == 120
        ch = next(c for c in summary.channels.values() if c.topic == "/t/PolicyWeights")
        assert yaml.safe_load(ch.metadata["offered_qos_profiles"])[0]["durability"] == "transient_local"
        assert ch.metadata["topic_type_hash"] == definitions.type_hash("neuroloop_msgs/msg/PolicyWeights")
        assert {s.name for s in summary.schemas.values()} == set(TYPES)
        meta = {m.name: m for m in reader.iter_metadata()}
        assert yaml.safe_load(meta["rosbag2"].metadata["serialized_metadata"])["message_count"] == 120


def test_metadata_yaml_is_rosbag2_v9(tmp_path, typestore, definitions):
    w, _ = write_bag(tmp_path / "b", typestore, definitions, n=5)
    w.close()
    d = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert d["version"] == 9 and d["storage_identifier"] == "mcap" and d["ros_distro"] == "jazzy"
    assert d["message_count"] == 30 and d["relative_file_paths"] == ["b_0.mcap"]
    assert d["starting_time"]["nanoseconds_since_epoch"] == 1_700_000_000_000_000_000
    assert d["duration"]["nanoseconds"] == 29_000_000
    assert d["files"][0] == {"path": "b_0.mcap", "starting_time": d["starting_time"], "duration": d["duration"],
                             "message_count": 30}
    assert (d["compression_format"], d["compression_mode"]) == ("", "")
    topics = {t["topic_metadata"]["name"]: t for t in d["topics_with_message_count"]}
    fw = topics["/t/FnirsWindow"]
    assert fw["message_count"] == 5 and fw["topic_metadata"]["serialization_format"] == "cdr"
    assert fw["topic_metadata"]["type"] == "neuroloop_msgs/msg/FnirsWindow"
    assert fw["topic_metadata"]["type_description_hash"] == definitions.type_hash("neuroloop_msgs/msg/FnirsWindow")
    q = fw["topic_metadata"]["offered_qos_profiles"]
    assert isinstance(q, list) and q[0] == {
        "history": "keep_last", "depth": 1000, "reliability": "reliable", "durability": "volatile",
        "deadline": {"sec": 0, "nsec": 0}, "lifespan": {"sec": 0, "nsec": 0}, "liveliness": "automatic",
        "liveliness_lease_duration": {"sec": 0, "nsec": 0}, "avoid_ros_namespace_conventions": False}
    assert read_metadata(tmp_path / "b").topic("/t/String").offered_qos_profiles == [BEST_EFFORT]


def test_a_writer_that_dies_leaves_a_readable_bag_and_recover_completes_it(tmp_path, typestore, definitions):
    bag = tmp_path / "crash"
    w, sent = write_bag(bag, typestore, definitions, n=200, chunk_size=4096, metadata_interval_s=0)
    committed = w.committed_count
    assert 0 < committed < 1200  # the open chunk is not on disk yet: that is what a crash loses
    # No close(): exactly the state `kill -9` leaves, since chunks are written unbuffered.
    meta = read_metadata(bag)
    assert meta.message_count == committed
    with pytest.raises(Exception):
        list(read_ros2_messages(str(bag / "crash_0.mcap")))  # no summary/footer: seeking readers refuse
    r = BagReader(bag)
    scan = r.scan()
    assert not scan.complete and scan.message_count == committed
    got = {}
    for m in BagReader(bag).messages():
        got.setdefault(m.topic, []).append(m.data)
    for topic, data in got.items():
        assert data == sent[topic][:len(data)]  # a gap-free prefix of what was written
    report = recover(bag)
    assert not report.was_complete and report.messages == committed
    assert sum(1 for _ in read_ros2_messages(str(bag / "crash_0.mcap"))) == committed
    with AnyReader([bag]) as ar:
        assert sum(1 for _ in ar.messages()) == committed
        assert {c.topic: c.msgcount for c in ar.connections} == {t: len(v) for t, v in got.items()}
    assert read_metadata(bag).message_count == committed and BagReader(bag).complete
    # Recovering a complete bag changes nothing but restores a lost metadata.yaml.
    (bag / "metadata.yaml").unlink()
    assert recover(bag).was_complete and read_metadata(bag).message_count == committed


def test_reader_survives_a_cut_at_any_byte(tmp_path, typestore, definitions):
    w, sent = write_bag(tmp_path / "full", typestore, definitions, n=40, chunk_size=2048)
    w.close()
    data = (tmp_path / "full" / "full_0.mcap").read_bytes()
    total = 0
    for cut in np.linspace(40, len(data) - 1, 25).astype(int):
        d = tmp_path / f"cut{cut}"
        d.mkdir()
        (d / f"cut{cut}_0.mcap").write_bytes(data[:cut])
        msgs = list(BagReader(d).messages())
        for m in msgs:
            assert m.data in sent[m.topic]
        rep = recover(d)
        assert rep.messages == len(msgs) and sum(1 for _ in read_ros2_messages(str(d / f"cut{cut}_0.mcap"))) == len(msgs)
        total += len(msgs)
    assert total > 0


def test_time_based_flush_bounds_what_a_crash_loses(tmp_path, typestore, definitions):
    w = BagWriter(tmp_path / "slow", definitions=definitions, chunk_size=1 << 20, flush_interval_s=0.05,
                  metadata_interval_s=0)
    w.add_topic("/s", "std_msgs/msg/String", [RELIABLE])
    w.write("/s", bytes(typestore.serialize_cdr(make_message(typestore, "std_msgs/msg/String", 0), "std_msgs/msg/String")), 1)
    assert w.committed_count == 0
    time.sleep(0.06)
    w.tick()
    assert w.committed_count == 1 and read_metadata(tmp_path / "slow").message_count == 1
    assert len(list(BagReader(tmp_path / "slow").messages())) == 1
    w.close()


def test_writer_refuses_to_clobber_and_checks_arguments(tmp_path, definitions):
    BagWriter(tmp_path / "x", definitions=definitions).close()
    with pytest.raises(BagError, match="exists and is not empty"):
        BagWriter(tmp_path / "x", definitions=definitions)
    BagWriter(tmp_path / "x", definitions=definitions, overwrite=True).close()
    with pytest.raises(BagError, match="compression"):
        BagWriter(tmp_path / "y", compression="gzip")
    w = BagWriter(tmp_path / "z", definitions=definitions)
    with pytest.raises(BagError, match="not registered"):
        w.write("/nope", b"\0\1\0\0", 1)
    w.close()


def test_playback_schedule_rate_filter_and_remap(tmp_path, typestore, definitions):
    w, sent = write_bag(tmp_path / "p", typestore, definitions, n=10)  # 60 messages, 1 ms apart
    w.close()
    r = BagReader(tmp_path / "p")
    pb = Playback(r, topics=["/t/String", "/t/Episode"], remaps=parse_remaps("/t/String:=/replay/s"), rate=2.0)
    assert pb.total == 20
    pb.start(100.0)
    first = pb.due(100.0)
    assert [o.topic for o in first] == ["/t/Episode"]  # the selection's first message is due at once
    span = (max(m.log_time_ns for m in r.messages(["/t/String", "/t/Episode"]))
            - min(m.log_time_ns for m in r.messages(["/t/String", "/t/Episode"]))) / 1e9
    rest = pb.due(100.0 + span / 2 - 1e-4)
    assert not pb.done and len(first) + len(rest) == 19
    assert len(pb.due(100.0 + span / 2 + 1e-4)) == 1 and pb.done
    fast = Playback(BagReader(tmp_path / "p"), rate=0)
    fast.start(0.0)
    out = fast.due(0.0, limit=1000)
    assert len(out) == 60 and [o.message.data for o in out if o.topic == "/t/Episode"] == sent["/t/Episode"]
    with pytest.raises(ValueError, match="not in the bag"):
        Playback(r, topics=["/nope"])
    with pytest.raises(ValueError, match="from:=/to"):
        parse_remaps("/a=/b")


def test_cli_bag_info_and_recover(tmp_path, typestore, definitions, capsys):
    from neuroloop_nodes.tools.nl_cli import main

    w, _ = write_bag(tmp_path / "c", typestore, definitions, n=50, chunk_size=2048)
    data = (tmp_path / "c" / "c_0.mcap").read_bytes()  # a bag as a crash leaves it: chunks, no summary
    meta = (tmp_path / "c" / "metadata.yaml").read_bytes()  # and metadata.yaml as the writer last wrote it
    w.close()
    (tmp_path / "c" / "c_0.mcap").write_bytes(data[: len(data) - 100])
    (tmp_path / "c" / "metadata.yaml").write_bytes(meta)
    assert main(["bag", "info", str(tmp_path / "c")]) == 0
    out = capsys.readouterr().out
    assert "NOT FINISHED" in out and "bag recover" in out and "Topic: /t/FnirsWindow" in out
    assert main(["bag", "recover", str(tmp_path / "c")]) == 0
    assert "was cut off" in capsys.readouterr().out
    assert main(["bag", "info", str(tmp_path / "c")]) == 0
    assert "State:             complete" in capsys.readouterr().out


def test_reader_and_recover_accept_a_bag_written_by_rosbags(tmp_path, typestore):
    """Bags from other writers (rosbags here; rosbag2 writes the same layout) play through our reader."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    name = "neuroloop_msgs/msg/FnirsWindow"
    sent = []
    with Writer(tmp_path / "other", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/w", name, typestore=typestore)
        for i in range(30):
            sent.append(bytes(typestore.serialize_cdr(make_message(typestore, name, i), name)))
            w.write(conn, 1000 + i, sent[-1])
    r = BagReader(tmp_path / "other")
    assert r.complete and r.topics["/w"].type == name and r.topics["/w"].message_count == 30
    assert [m.data for m in r.messages()] == sent and [m.log_time_ns for m in r.messages()][:2] == [1000, 1001]
    assert recover(tmp_path / "other").was_complete
