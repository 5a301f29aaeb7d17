"""The live loop as separate node processes: decode, apply, learn, act, record, replay.

One short run (module fixture) is checked from every side: the bag read by
an independent reader (rosbags), the learner's applied-feedback log, its
status and checkpoint. Separate tests replay the bag into a fresh decoder and
inject faults (decoder restart, learner restart, malformed messages).
"""

from __future__ import annotations

import csv
import math
import re
import signal
import time
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np
import pytest
import yaml

from ..report.test_browser_check import browser  # noqa: F401 - the fixture (skips, or fails in CI, without Chromium)
from .conftest import REPO, NodeProcess, next_domain
from .graph import Graph, write_params

pytestmark = pytest.mark.ros

PASSIVE_001_DEMOS = None  # filled lazily from the dataset


def read_bag(path: Path) -> dict[str, list]:
    """Every message of a bag, deserialised by rosbags from the definitions embedded in the bag."""
    from rosbags.highlevel import AnyReader

    out: dict[str, list] = defaultdict(list)
    with AnyReader([Path(path)]) as reader:
        for conn, _, raw in reader.messages():
            out[conn.topic].append(reader.deserialize(raw, conn.msgtype))
    return out


@pytest.fixture(scope="module")
def module_tmp(tmp_path_factory):
    return tmp_path_factory.mktemp("loop")


@pytest.fixture(scope="module")
def loop_run(module_tmp, loop_assets, ros_env_base):
    """Run the whole graph once until the learner finishes its 2500 steps."""
    env = dict(ros_env_base, ROS_DOMAIN_ID=next_domain(), ROS_LOG_DIR=str(module_tmp / "log"))
    started: list[NodeProcess] = []

    def start_node(name, *args):
        p = NodeProcess(name, list(args), env, module_tmp)
        started.append(p)
        return p

    run_dir, bag_dir = module_tmp / "run", module_tmp / "bag"
    params = write_params(module_tmp, loop_assets, run_dir, bag_dir)
    try:  # a node that fails to start raises from Graph(): the others are stopped below all the same
        g = Graph(start_node, params)
        assert g.nodes["learner"].wait(240) == 0, g.nodes["learner"].output()
        # producers first, the recorder last, so everything in flight is decoded and recorded
        codes = {n: g.nodes[n].stop(signal.SIGINT, timeout=30) for n in ("fnirs_replay", "sim", "decoder", "recorder")}
        assert codes == {"recorder": 0, "decoder": 0, "sim": 0, "fnirs_replay": 0}, \
            {n: p.output()[-2000:] for n, p in g.nodes.items()}
        for p in g.nodes.values():
            assert "Traceback" not in p.output(), p.output()
    finally:
        for p in started:
            p.kill_tree()
    return {"run": run_dir, "bag": bag_dir, "env": env, "nodes": g.nodes, "params": params, "assets": loop_assets}


def test_windows_are_decoded_and_the_bag_holds_every_topic(loop_run):
    bag = read_bag(loop_run["bag"])
    for topic in ("/fnirs/windows", "/neural_feedback", "/demonstrations", "/episodes", "/policy_weights",
                  "/learner_status", "/joint_states", "/scene_poses"):
        assert bag[topic], f"no {topic} in the bag"
    windows = {w.window_index: w for w in bag["/fnirs/windows"]}
    feedback = {f.window_index: f for f in bag["/neural_feedback"]}
    assert len(windows) == len(bag["/fnirs/windows"])  # no duplicates
    assert set(feedback) == set(windows)  # every window decoded, nothing else
    recorded = [w for w in windows.values() if w.source == 0]
    participant = [w for w in windows.values() if w.source == 1]
    assert len(recorded) > 200 and participant, (len(recorded), len(participant))
    # the per-participant bundle decoded each window with the model that was not trained on it
    from neuroloop_nodes.decoders.registry import load_artifact

    bundle = load_artifact(loop_run["assets"]["bundle"])
    early = 0
    for w in recorded[::7] + participant[::7]:
        start = w.recording_stamp.sec + w.recording_stamp.nanosec * 1e-9 - bundle.feature_spec.window_seconds
        model = bundle.model_for(w.participant, f"{w.participant}_RW", start)
        early += model is bundle.members[w.participant].early
        want = model.decode_batch(np.asarray(w.features, np.float64)[None])
        assert feedback[w.window_index].predicted_class == want[0][0], w.window_index
    assert feedback[recorded[0].window_index].decoder_id.startswith("per_participant:")
    assert 0 < early < len(recorded[::7] + participant[::7])  # both models of participant 001 were used
    # counts in metadata.yaml agree with what the reader found
    meta = yaml.safe_load((loop_run["bag"] / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert counts == {k: len(v) for k, v in bag.items()}
    # demonstrations: all of participant 001's passive episodes, in one finite stream
    demos = bag["/demonstrations"]
    assert len(demos) == demos[0].sequence_length and sorted(d.sequence_index for d in demos) == list(range(len(demos)))


def test_feedback_was_applied_to_the_intended_transitions(loop_run):
    bag = read_bag(loop_run["bag"])
    feedback = {f.window_index: f for f in bag["/neural_feedback"]}
    windows = {w.window_index: w for w in bag["/fnirs/windows"]}
    demos = {d.episode_id: d for d in bag["/demonstrations"]}
    rows = list(csv.DictReader((loop_run["run"] / "feedback_applied.csv").open()))
    by_source = Counter(r["source"] for r in rows)
    assert by_source["demonstration"] > 0 and by_source["online"] > 0
    expected_demo = {(eid, t) for eid, d in demos.items() for t, w in enumerate(d.window_indices) if w >= 0}
    applied_demo = set()
    for r in rows:
        eid, step, w, cls = int(r["episode_id"]), int(r["step"]), int(r["window_index"]), int(r["predicted_class"])
        assert feedback[w].predicted_class == cls and math.isclose(feedback[w].confidence, float(r["confidence"]), rel_tol=1e-5)
        if r["source"] == "demonstration":
            assert demos[eid].window_indices[step] == w  # the window the replay aligned to this step
            applied_demo.add((eid, step))
        else:
            win = windows[w]
            # loop.yaml's feedback.credit response: a window credits the steps its response covers,
            # within feedback.spread_steps (10) of the step it reacts to
            assert win.source == 1 and win.episode_id == eid and abs(step - win.step_index) <= 10
    assert applied_demo == expected_demo  # every aligned demonstration step got its feedback
    status = bag["/learner_status"][-1]
    # online windows still being decoded when an episode's wait ends are counted, not applied
    assert status.feedback_applied == len(rows) and status.messages_rejected == 0
    assert status.feedback_missing <= 0.1 * by_source["online"]


def test_the_policy_version_advanced_and_evaluations_were_recorded(loop_run):
    bag = read_bag(loop_run["bag"])
    versions = [w.version for w in bag["/policy_weights"]]
    assert max(versions) > 0 and versions == sorted(versions)
    status = bag["/learner_status"][-1]
    assert status.phase == 4 and status.policy_version == max(versions) and status.updates > 0
    assert status.injected_steps > 0 and status.env_steps + status.injected_steps >= 2500
    evals = [l for l in (loop_run["run"] / "eval.csv").read_text().splitlines()[1:]]
    assert len(evals) >= 2
    assert (loop_run["run"] / "learning_curve.png").stat().st_size > 1000
    assert "| env steps |" in (loop_run["run"] / "summary.md").read_text()
    # the sim acted with published policies: online episodes name versions that exist
    assert {e.policy_version for e in bag["/episodes"]} <= set(versions) | {0}


def test_every_recorded_message_is_stamped_on_the_loop_clock(loop_run):
    """header.stamp is the publisher's clock at publication for every topic; a window's place in the
    recording is its own field (FnirsWindow.recording_stamp), on the dataset's clock."""
    from rosbags.highlevel import AnyReader

    stamped, lags = Counter(), defaultdict(list)
    recording = []
    with AnyReader([loop_run["bag"]]) as reader:
        for conn, log_ns, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if not hasattr(msg, "header"):
                continue
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            assert stamp > 0, (conn.topic, msg.header)
            stamped[conn.topic] += 1
            lags[conn.topic].append((log_ns - stamp) / 1e9)  # received (recorder) minus stamped (publisher)
            if conn.topic == "/fnirs/windows":
                recording.append(msg.recording_stamp.sec + msg.recording_stamp.nanosec * 1e-9)
    assert set(stamped) >= {"/fnirs/windows", "/neural_feedback", "/demonstrations", "/episodes", "/policy_weights",
                            "/learner_status", "/joint_states", "/scene_poses"}, stamped
    for topic, lag in lags.items():
        # the same clock as the recorder's receive time: published at most a few seconds before it was recorded
        assert 0 <= min(lag) and max(lag) < 10.0, (topic, min(lag), max(lag))
    # the synthetic dataset's clock lies in autumn 2024 (data/synthetic.py), far from the loop's
    assert recording and all(1.72e9 < t < 1.735e9 for t in recording), (min(recording), max(recording))


@pytest.fixture(scope="module")
def report_page(loop_run, module_tmp) -> Path:
    from neuroloop_nodes.report.page import write_report
    from neuroloop_nodes.report.video import VideoConfig

    return write_report(loop_run["run"], bag=loop_run["bag"], out=module_tmp / "report.html",
                        video_options=VideoConfig(episodes=1, stride=5))


def test_the_report_page_shows_the_run(report_page):
    """./nl report on a real run: every section has its figure, the final policy is on an animated GIF."""
    import base64
    import io

    from PIL import Image

    page = report_page.read_text()
    imgs = re.findall(r'<img alt="([^"]+)" src="data:(image/\w+);base64,([^"]+)"', page)
    assert [a for a, _, _ in imgs] == ["learning curve", "feedback timeline", "confusion matrix",
                                       "augmentation distribution", "throughput and latency", "final policy video"], \
        re.sub(r"base64,[^\"]+", "", page)
    gif = Image.open(io.BytesIO(base64.b64decode(imgs[-1][2])))
    assert imgs[-1][1] == "image/gif" and gif.n_frames >= 5 and gif.size == (320, 240)
    text = re.sub(r"<[^>]+>", " ", page)
    assert re.search(r"simulated participant: balanced accuracy \d\.\d\d", text)
    assert re.search(r"window published -&gt; feedback at the learner\s+p50 [\d.]+ ms", text)
    # the injection phase and the online phase apart (recorded windows; the simulated participant's)
    assert re.search(r"of which recorded windows \(injection phase\)\s+p50 [\d.]+ ms", text)
    assert re.search(r"of which the simulated participant\S* \(online phase\)\s+p50 [\d.]+ ms", text)  # ' escaped
    assert "could not render" not in text and "no bag found" not in text


def test_the_report_page_with_its_video_opens_in_a_headless_browser(report_page, browser):
    from neuroloop_nodes.report.browser_check import check_page

    res = check_page(report_page, browser=browser)
    assert res["errors"] == [], res["errors"]
    assert len(res["images"]) == 6 and all(i["complete"] and i["width"] > 0 for i in res["images"]), res["images"]
    assert res["images"][-1]["type"] == "image/gif" and res["images"][-1]["width"] == 320


def test_mcap_ros2_support_decodes_every_message(loop_run):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    mcap = next(loop_run["bag"].glob("*.mcap"))
    with mcap.open("rb") as fh:
        n = sum(1 for _ in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    assert n == sum(len(v) for v in read_bag(loop_run["bag"]).values())


def test_replaying_the_bag_into_a_decoder_reproduces_the_feedback(loop_run, start_node, loop_assets, tmp_path):
    original = {f.window_index: f for f in read_bag(loop_run["bag"])["/neural_feedback"]}
    rec = start_node("recorder", "--ros-args", "-p", f"output_dir:={tmp_path / 'replayed'}", "-p", "topics:=/neural_feedback",
                     "-p", "progress_period_s:=0.5")
    dec = start_node("decoder", "--ros-args", "--params-file", str(loop_run["params"]))
    rec.wait_for("ready", 60)
    dec.wait_for("ready", 60)
    player = start_node("bag_player", "--ros-args", "-p", f"bag:={loop_run['bag']}", "-p", "topics:=/fnirs/windows",
                        "-p", "rate:=10.0", "-p", "wait_for_subscribers:=2")
    assert player.wait(120) == 0, player.output()
    # at least the original's count: the bag may hold windows the graph stopped before it decoded
    deadline = time.monotonic() + 60
    while max(map(int, re.findall(r"recorded (\d+) messages", rec.output())), default=0) < len(original):
        assert time.monotonic() < deadline, rec.output()
        time.sleep(0.2)
    assert dec.stop() == 0 and rec.stop() == 0
    replayed = {f.window_index: f for f in read_bag(tmp_path / "replayed")["/neural_feedback"]}
    assert set(replayed) >= set(original)
    fields = ["predicted_class", "confidence", "error_estimate", "granularity", "episode_id", "step_index",
              "participant", "decoder_id", "noise_applied"]
    for w, f in original.items():
        r = replayed[w]
        for k in fields:
            a, b = getattr(f, k), getattr(r, k)
            assert a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b)), (w, k, a, b)
        assert np.array_equal(f.class_probabilities, r.class_probabilities)
        # stamped when the replay's decoder published it (the loop clock), after the original run
        assert (r.header.stamp.sec, r.header.stamp.nanosec) > (f.header.stamp.sec, f.header.stamp.nanosec)


MALFORMED = """
import sys, time, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy
from neuroloop_msgs.msg import Episode, NeuralFeedback
rclpy.init()
n = rclpy.create_node("malformed_publisher")
q = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
ep_pub = n.create_publisher(Episode, "episodes", q)
fb_pub = n.create_publisher(NeuralFeedback, "neural_feedback", q)
def learner_subscribes(topic):  # the recorder subscribes too: a bare count is not enough
    return any(i.node_name == "learner" for i in n.get_subscriptions_info_by_topic(topic))
t0 = time.monotonic()
def all_matched(pub, topic):  # every subscriber the graph shows is matched to this writer
    return pub.get_subscription_count() >= len(n.get_subscriptions_info_by_topic(topic))
while not (learner_subscribes("/episodes") and learner_subscribes("/neural_feedback")
           and all_matched(ep_pub, "/episodes") and all_matched(fb_pub, "/neural_feedback")):
    rclpy.spin_once(n, timeout_sec=0.05)
    assert time.monotonic() - t0 < 30, "learner never matched"
bad = Episode(episode_id=10**9, n_steps=50, obs_dim=25, goal_dim=3, action_dim=4, observations=[0.0] * 7)
ep_pub.publish(bad)
fb_pub.publish(NeuralFeedback(window_index=10**6, granularity=1, predicted_class=7, confidence=0.5))
fb_pub.publish(NeuralFeedback(window_index=10**6 + 1, granularity=1, predicted_class=1, confidence=2.0))
from rclpy.duration import Duration
assert ep_pub.wait_for_all_acked(Duration(seconds=10)) and fb_pub.wait_for_all_acked(Duration(seconds=10))
"""


def test_faults_decoder_restart_learner_resume_malformed_input_recorder_crash(start_node, loop_assets, tmp_path, ros_env):
    import subprocess

    from neuroloop_nodes.agent.learner import Learner
    from neuroloop_nodes.recording.reader import BagReader
    from neuroloop_nodes.recording.recover import recover

    run_dir, bag_dir = tmp_path / "run", tmp_path / "bag"
    # A budget the run never reaches: the test ends it, so it does not depend on how fast the machine is.
    params = write_params(tmp_path, loop_assets, run_dir, bag_dir, total_steps=10**8, **{"eval.every_steps": 1000})
    g = Graph(start_node, params)
    learner = g.nodes["learner"]
    learner.wait_for(r"eval at \d+ env steps", timeout=120)  # online learning is under way

    # 1. the decoder dies mid-run: the learner keeps going, windows without feedback are counted;
    #    malformed input is rejected with a reason and counted
    g.nodes["decoder"].proc.kill()
    g.nodes["decoder"].proc.wait()
    subprocess.run([str(REPO / ".venv/bin/python"), "-c", MALFORMED], env=ros_env, check=True, timeout=60)
    learner.wait_for(r"rejected online episode: Episode 1000000000: field 'observations' has 7 values", timeout=30)
    learner.wait_for(r"field 'predicted_class' is 7, expected 0..2", timeout=30)
    learner.wait_for(r"field 'confidence' is 2.0, expected \[0, 1\]", timeout=30)
    n_evals = len(__import__("re").findall(r"eval at", learner.output()))
    deadline = time.monotonic() + 120
    while len(__import__("re").findall(r"eval at", learner.output())) < n_evals + 1 and time.monotonic() < deadline:
        time.sleep(0.2)
    assert learner.proc.poll() is None, learner.output()
    g.start("decoder").wait_for("ready", timeout=60)

    # 2. the learner dies (kill -9): a restarted learner resumes from its checkpoint
    ckpt = run_dir / "checkpoint.pt"
    t_restart = time.time()
    deadline = time.monotonic() + 60
    while not (ckpt.exists() and ckpt.stat().st_mtime > t_restart + 0.5) and time.monotonic() < deadline:
        time.sleep(0.2)
    learner.proc.kill()
    learner.proc.wait()
    saved = Learner.read_checkpoint(ckpt)
    steps, extra = saved["counters"]["env_steps"], saved["extra"]
    assert steps > 0 and extra["injected"] and extra["counters"]["messages_rejected"] == 3
    assert extra["counters"]["feedback_missing"] > 0  # participant windows sent while the decoder was down
    rows_before = len(extra["rows"])
    learner2 = g.start("learner")
    m = learner2.wait_for(r"resumed from .*checkpoint.pt: (\d+) env steps", timeout=90)
    assert int(m.group(1)) == steps
    m = learner2.wait_for(r"eval at (\d+) env steps", timeout=120)
    first = int(m.group(1))
    if first == steps:  # the checkpoint was written with this evaluation due: it is owed, then the run goes on
        assert extra["next_eval"] <= steps, extra["next_eval"]
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not any(
                int(x) > steps for x in __import__("re").findall(r"eval at (\d+) env steps", learner2.output())):
            time.sleep(0.2)
        first = max(int(x) for x in __import__("re").findall(r"eval at (\d+) env steps", learner2.output()))
    assert first > steps  # it learns on from where it was
    assert learner2.stop() == 0, learner2.output()
    rows = (run_dir / "eval.csv").read_text().splitlines()[1:]
    assert len(rows) > rows_before  # evaluations before the crash survive in the resumed run's results

    # 3. the recorder crashes (kill -9): the bag stays readable, recover completes it
    g.nodes["recorder"].proc.kill()
    g.nodes["recorder"].proc.wait()
    for n in ("fnirs_replay", "sim", "decoder"):
        assert g.nodes[n].stop() == 0, g.nodes[n].output()
    reader = BagReader(bag_dir)
    assert not reader.complete and reader.scan().message_count > 100
    topics = reader.topics
    assert topics["/episodes"].message_count > 20 and topics["/learner_status"].message_count > 2
    report = recover(bag_dir)
    assert not report.was_complete and report.messages == reader.scan().message_count
    assert sum(len(v) for v in read_bag(bag_dir).values()) == report.messages
    assert BagReader(bag_dir).complete


def test_fnirs_replay_refuses_a_bag_recorded_with_another_definition(start_node, tmp_path):
    """Raw CDR replays only into the definition it was recorded with (e.g. bags from before
    FnirsWindow.recording_stamp): the node says so and exits 2 instead of sending garbage."""
    from neuroloop_nodes.recording.bag import BagWriter

    with BagWriter(tmp_path / "old") as w:
        w.add_topic("/fnirs/windows", "neuroloop_msgs/msg/FnirsWindow", type_hash="RIHS01_" + "0" * 64)
        w.write("/fnirs/windows", b"\0\1\0\0" + bytes(60), 1)
    replay = start_node("fnirs_replay", "--ros-args", "-p", "source:=bag", "-p", f"bag:={tmp_path / 'old'}")
    assert replay.wait(60) == 2, replay.output()
    assert "was recorded as neuroloop_msgs/msg/FnirsWindow RIHS01_000" in replay.output()
    assert "cannot be replayed" in replay.output()


def test_fnirs_replay_streams_a_recorded_bag(start_node, tmp_path):
    """The committed sample bag replays through fnirs_replay (source: bag) byte for byte."""
    from neuroloop_nodes.recording.reader import BagReader

    sample = REPO / "bags" / "sample_loop"
    want: dict[str, list] = {}
    for m in BagReader(sample).messages(topics=["/fnirs/windows", "/demonstrations"]):
        want.setdefault(m.topic, []).append(m.data)
    rec = start_node("recorder", "--ros-args", "-p", f"output_dir:={tmp_path / 'again'}",
                     "-p", "topics:=/fnirs/windows,/demonstrations", "-p", "progress_period_s:=0.5")
    rec.wait_for("ready", 60)
    total = sum(len(v) for v in want.values())
    replay = start_node("fnirs_replay", "--ros-args", "-p", "source:=bag", "-p", f"bag:={sample}",
                        "-p", "rate_factor:=20.0", "-p", "wait_for_nodes:=recorder")
    replay.wait_for("replay finished", timeout=120)
    rec.wait_for(rf"recorded {total} messages", timeout=60)
    assert replay.stop() == 0 and rec.stop() == 0
    got = {}
    for m in BagReader(tmp_path / "again").messages():
        got.setdefault(m.topic, []).append(m.data)
    assert {k: sorted(v) for k, v in got.items()} == {k: sorted(v) for k, v in want.items()}


def test_the_learner_node_writes_tensorboard_scalars_in_its_run_directory(loop_run):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(loop_run["run"]))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"eval/success_rate", "train/critic_loss", "neural/mean_bonus", "neural/label_balanced_accuracy"} <= tags
    import pandas as pd

    steps = pd.read_csv(loop_run["run"] / "eval.csv")["env_steps"].astype(int).tolist()
    assert [e.step for e in acc.Scalars("eval/success_rate")] == steps
