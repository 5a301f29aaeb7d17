"""The real fnirs_replay node with the causal simulated participant (participant_model: causal):
online episodes published over DDS come back as windows of the participant's modelled response,
each naming the episode and step it reacts to (read back from the recorder's bag with rosbags)."""

from __future__ import annotations

import signal
import sys
import time

from rosbags.highlevel import AnyReader

from tests.ros.conftest import start_recorder

PUBLISHER = r'''
import sys, time, dataclasses
import rclpy
from neuroloop_msgs.msg import Episode as EpisodeMsg
from neuroloop_nodes.data.demonstrations import load_demonstrations
from neuroloop_nodes.nodes.convert import episode_to_msg
from neuroloop_nodes.nodes.qos import TOPIC_EPISODES, TRAINING_DATA

rclpy.init()
node = rclpy.create_node("test_online_episodes")
pub = node.create_publisher(EpisodeMsg, TOPIC_EPISODES, TRAINING_DATA)
deadline = time.time() + 30
while pub.get_subscription_count() == 0 and time.time() < deadline:
    rclpy.spin_once(node, timeout_sec=0.1)
demos = load_demonstrations(sys.argv[1], "passive")
for i in range(3):
    pub.publish(episode_to_msg(dataclasses.replace(demos[i], source="online", episode_id=500 + i), EpisodeMsg))
    rclpy.spin_once(node, timeout_sec=0.2)
time.sleep(3.0)
node.destroy_node()
rclpy.shutdown()
'''


def test_online_episodes_come_back_as_the_causal_participants_windows(start_node, small_v3_dataset, ros_env, tmp_path):
    root, _ = small_v3_dataset
    bag = tmp_path / "bag"
    rec = start_recorder(start_node, bag, "topics:=/fnirs/windows")
    rep = start_node("fnirs_replay", "--ros-args", "-p", "source:=dataset", "-p", f"dataset_dir:={root}",
                     "-p", "participants:=001", "-p", "publish_demonstrations:=false", "-p", "rate_factor:=0.0",
                     "-p", "feedback.mode:=decoded", "-p", "participant_model:=causal", "-p", "participant:='001'",
                     "-p", "haemodynamic_delay_s:=5.0", "-p", "wait_for_nodes:=recorder")
    rep.wait_for(r"simulated participant on", 60)
    pub = start_node("publisher", env=ros_env, cmd=[sys.executable, "-c", PUBLISHER, str(root)])
    assert pub.wait(90) == 0, pub.output()
    time.sleep(2.0)
    assert rec.stop(signal.SIGINT) == 0, rec.output()
    assert rep.stop(signal.SIGINT) in (0, -2), rep.output()
    with AnyReader([bag]) as ar:
        windows = [ar.deserialize(raw, con.msgtype) for con, _, raw in ar.messages()]
    mine = [w for w in windows if w.source == 1]  # SOURCE_PARTICIPANT
    assert len(mine) > 6, rep.output()
    assert {w.episode_id for w in mine} <= {500, 501, 502} and 500 in {w.episode_id for w in mine}
    assert all(w.participant == "001" and w.labels_known and w.n_samples == 21 for w in mine)
    # windows come in time order, each reacting to a step seen before its end
    stamps = [w.recording_stamp.sec + w.recording_stamp.nanosec * 1e-9 for w in mine]
    assert stamps == sorted(stamps)
