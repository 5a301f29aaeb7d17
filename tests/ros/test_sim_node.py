"""The sim node on its own: episodes, /clock, joint states, the Evaluate service, policy checks."""

from __future__ import annotations

import json
import subprocess

import pytest

from .conftest import REPO

pytestmark = pytest.mark.ros

CLIENT = r"""
import json, sys, time
import numpy as np, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy, HistoryPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from neuroloop_msgs.msg import Episode, PolicyWeights
from neuroloop_msgs.srv import Evaluate
from neuroloop_nodes.agent.config import LearnerConfig
from neuroloop_nodes.agent.learner import EnvSpec, Learner
from neuroloop_nodes.nodes.convert import actor_state_to_msg, msg_to_episode

rclpy.init()
n = rclpy.create_node("sim_client")
got = {"clock": [], "joints": 0, "episodes": []}
td = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.TRANSIENT_LOCAL)
latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
n.create_subscription(Clock, "/clock", lambda m: got["clock"].append(m.clock.sec + m.clock.nanosec * 1e-9), 10)
from rclpy.qos import qos_profile_sensor_data  # best effort, as the sim offers visualisation data
n.create_subscription(JointState, "joint_states", lambda m: got.__setitem__("joints", len(m.name)), qos_profile_sensor_data)
n.create_subscription(Episode, "episodes", lambda m: got["episodes"].append(msg_to_episode(m)), td)
weights = n.create_publisher(PolicyWeights, "policy_weights", latched)
client = n.create_client(Evaluate, "evaluate")
assert client.wait_for_service(timeout_sec=60)

def call(**kw):
    f = client.call_async(Evaluate.Request(**kw))
    rclpy.spin_until_future_complete(n, f, timeout_sec=120)
    return f.result()

before = call(n_episodes=2)
t0 = time.monotonic()
while (len(got["episodes"]) < 2 or len(got["clock"]) < 3 or not got["joints"]) and time.monotonic() - t0 < 60:
    rclpy.spin_once(n, timeout_sec=0.05)
cfg = LearnerConfig.from_dict({"ddpg": {"actor_hidden": [64, 64]}})
from neuroloop_nodes.sim.fetch import make_env
learner = Learner(cfg, EnvSpec.from_env(make_env()))
state = actor_state_to_msg(learner.actor_state(), PolicyWeights)
bad = actor_state_to_msg(learner.actor_state(), PolicyWeights)
bad.parameters = bad.parameters[:10]
weights.publish(bad)
time.sleep(0.5)
state.version = 3
weights.publish(state)
t0 = time.monotonic()
while time.monotonic() - t0 < 30:
    res = call(n_episodes=3, policy_version=3, seed=5)
    if res.accepted:
        break
    time.sleep(0.2)
too_new = call(n_episodes=1, policy_version=99)
eps = got["episodes"]
print(json.dumps({
    "before": [before.accepted, before.message], "after": [res.accepted, res.policy_version, res.n_episodes,
                                                            res.success_rate, res.mean_return],
    "too_new": [too_new.accepted, too_new.message], "clock": got["clock"][:5], "joints": got["joints"],
    "episodes": [[e.n_steps, e.source, e.episode_id] for e in eps[:2]],
}))
"""


def test_sim_publishes_episodes_clock_and_evaluates_on_request(start_node, ros_env):
    sim = start_node("sim", "--ros-args", "-p", "wait_for_weights:=false", "-p", "publish_clock:=true")
    sim.wait_for("ready", 60)
    out = subprocess.run([str(REPO / ".venv/bin/python"), "-c", CLIENT], env=ros_env, capture_output=True,
                         text=True, timeout=240)
    assert out.returncode == 0, out.stderr[-3000:]
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert r["before"] == [False, "no policy received yet"]
    assert r["after"][:3] == [True, 3, 3] and 0.0 <= r["after"][3] <= 1.0 and -50.0 <= r["after"][4] <= 0.0
    assert r["too_new"][0] is False and "not received yet" in r["too_new"][1]
    assert r["episodes"] == [[50, "online", 0], [50, "online", 1]]
    clock = r["clock"]
    assert len(clock) >= 3 and clock == sorted(clock) and clock[0] > 0  # sim time: 0.04 s per step
    assert r["joints"] > 5
    sim.wait_for(r"rejected policy weights: PolicyWeights v0: field 'parameters' has 10 values", timeout=10)
    assert sim.stop() == 0
