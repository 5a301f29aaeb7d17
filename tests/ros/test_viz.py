"""The viz node's Foxglove WebSocket server, on a running graph (the sample bag played back).

A client speaking the Foxglove WebSocket protocol (the `websockets` library) subscribes to every
advertised channel and decodes each one's messages by its advertised schema: ros2msg/CDR with
mcap-ros2-support (Foxglove's own parsing rules), JSON, and protobuf (foxglove.SceneUpdate)
with the protobuf runtime from the FileDescriptorSet the server sends.
"""

from __future__ import annotations

import base64
import json
import re
import struct
import time

import pytest

from .conftest import REPO

pytestmark = pytest.mark.ros

LOOP_TOPICS = {"/fnirs/windows", "/neural_feedback", "/episodes", "/demonstrations", "/learner_status", "/joint_states",
               "/scene_poses"}
VIZ_TOPICS = {"/viz/fnirs", "/viz/decoding", "/viz/learner", "/viz/scene"}


def _decoder(ch: dict):
    if ch["encoding"] == "json":
        return lambda b: json.loads(b)
    if ch["encoding"] == "cdr":
        from mcap.records import Schema
        from mcap_ros2.decoder import DecoderFactory

        schema = Schema(id=1, name=ch["schemaName"], encoding="ros2msg", data=ch["schema"].encode())
        return DecoderFactory().decoder_for("cdr", schema)
    if ch["encoding"] == "protobuf":
        from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

        fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(ch["schema"]))
        pool = descriptor_pool.DescriptorPool()
        for fd in fds.file:
            pool.Add(fd)
        cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(ch["schemaName"]))
        return cls.FromString
    raise AssertionError(f"unexpected encoding {ch['encoding']}")


def collect(port: int, want: set[str], timeout: float = 60.0, at_least: dict | None = None) -> tuple[dict, dict]:
    """Subscribe to every channel until each of ``want`` has a message and each topic of
    ``at_least`` that many; returns (channels by topic, decoded messages by topic)."""
    at_least = at_least or {}

    def done():
        return want <= set(got) and all(len(got.get(t, ())) >= n for t, n in at_least.items())

    from websockets.sync.client import connect

    channels, got, subs = {}, {}, {}
    deadline = time.monotonic() + timeout
    with connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], max_size=None) as ws:
        while time.monotonic() < deadline and not done():
            try:
                frame = ws.recv(timeout=0.5)
            except TimeoutError:
                continue
            if isinstance(frame, str):
                op = json.loads(frame)
                if op["op"] == "advertise":
                    new = []
                    for ch in op["channels"]:
                        channels[ch["topic"]] = ch
                        subs[len(subs) + 1] = (ch["topic"], _decoder(ch))
                        new.append({"id": len(subs), "channelId": ch["id"]})
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                continue
            assert frame[0] == 1, frame[:1]  # MessageData: opcode, subscription id, log time, payload
            sub, log_time = struct.unpack_from("<IQ", frame, 1)
            topic, decode = subs[sub]
            got.setdefault(topic, []).append((log_time, decode(frame[13:])))
    return channels, got


def test_foxglove_clients_receive_and_decode_every_channel(start_node, tmp_path):
    viz = start_node("viz", "--ros-args", "-p", "port:=0")
    port = int(viz.wait_for(r"WebSocket server on ws://127\.0\.0\.1:(\d+)", 90).group(1))
    player = start_node("bag_player", "--ros-args", "-p", f"bag:={REPO / 'bags' / 'sample_loop'}", "-p", "rate:=2.0",
                        "-p", "wait_for_subscribers:=1")
    # enough scenes that the arm has moved between some of them (the bag's first ones may be still)
    channels, got = collect(port, LOOP_TOPICS | VIZ_TOPICS, at_least={"/viz/scene": 12})
    player.stop()
    assert viz.stop() == 0, viz.output()
    assert LOOP_TOPICS | VIZ_TOPICS <= set(channels), sorted(channels)
    assert LOOP_TOPICS | VIZ_TOPICS <= set(got), {t: len(v) for t, v in got.items()}
    # the loop's own messages, decoded from the ros2msg definitions the server advertised
    assert channels["/fnirs/windows"]["schemaName"] == "neuroloop_msgs/msg/FnirsWindow"
    w = got["/fnirs/windows"][0][1]
    assert w.n_samples == 21 and len(w.channel_names) == 8 and w.recording_stamp.sec > 0
    fb = got["/neural_feedback"][0][1]
    assert 0 <= fb.confidence <= 1 and fb.decoder_id.startswith("mlp:")
    # each message's time is its header stamp (the loop clock)
    log_time, st = got["/learner_status"][0]
    assert log_time == st.header.stamp.sec * 10**9 + st.header.stamp.nanosec
    # plottable fNIRS channels, decoded vs true, learner progress
    f = got["/viz/fnirs"][0][1]
    assert {"L_O_DSI", "window_index", "recording_time"} <= set(f) and isinstance(f["L_O_DSI"], float)
    d = [m for _, m in got["/viz/decoding"] if "true_label" in m]
    assert d and all(m["agree"] in (0, 1) and m["decoded_class"] in (0, 1) for m in d)
    assert {"env_steps", "last_eval_success", "feedback_applied"} <= set(got["/viz/learner"][-1][1])
    # the robot scene: the arm's links, the table and the object as boxes, the goal
    assert channels["/viz/scene"]["schemaName"] == "foxglove.SceneUpdate"
    scenes = [m for _, m in got["/viz/scene"]]
    ids = {e.id for s in scenes for e in s.entities}
    assert {"robot0:shoulder_pan_link", "robot0:gripper_link", "table0", "object0"} <= ids, ids
    arm = [next(e for e in s.entities if e.id == "robot0:wrist_roll_link").cubes[0].pose.position for s in scenes]
    assert len({(round(p.x, 4), round(p.y, 4), round(p.z, 4)) for p in arm}) > 1  # the arm moves
    # the object is drawn where the sim's /scene_poses put it (PoseArray: [object, goal])
    obj = {(round(m.poses[0].position.x, 4), round(m.poses[0].position.y, 4), round(m.poses[0].position.z, 4))
           for _, m in got["/scene_poses"]}
    drawn = {(round(c.pose.position.x, 4), round(c.pose.position.y, 4), round(c.pose.position.z, 4))
             for s in scenes for e in s.entities if e.id == "object0" for c in e.cubes}
    assert obj & drawn, (sorted(obj)[:3], sorted(drawn)[:3])
    check_layout(got)


def check_layout(got: dict) -> None:
    """Every message path of the committed Foxglove layout names a channel served here and a field it has."""
    layout = json.loads((REPO / "foxglove" / "neuroloop_layout.json").read_text())
    paths = [p["value"] for cfg in layout["configById"].values() for p in cfg.get("paths", [])]
    paths += [cfg["topicPath"] for cfg in layout["configById"].values() if "topicPath" in cfg]
    assert len(paths) > 10
    for path in paths:
        topic = max((t for t in got if path == t or path.startswith(t + ".")), key=len, default=None)
        assert topic is not None, f"layout path {path}: no such channel"
        if path == topic:
            continue
        field, index = re.fullmatch(r"([a-z_]+)(?:\[(\d+)\])?", path[len(topic) + 1:]).groups()
        msgs = [m for _, m in got[topic]]
        if isinstance(msgs[0], dict):
            value = next((m[field] for m in msgs if field in m), None)
            assert value is not None, f"layout path {path}: no {field} in {topic}"
        else:
            value = getattr(msgs[-1], field)
        if index is not None:
            assert int(index) < len(value), (path, len(value))
    for cfg in layout["configById"].values():
        for topic in cfg.get("topics", {}):
            assert topic in got, topic


def test_the_server_refuses_a_non_loopback_bind(start_node):
    viz = start_node("viz", "--ros-args", "-p", "host:=0.0.0.0")
    assert viz.wait(60) == 2
    assert re.search(r"parameter 'host' is '0.0.0.0', not a loopback address", viz.output()), viz.output()
