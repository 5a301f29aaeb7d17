"""./nl topic list | echo | hz and ./nl node list on a running graph (a publisher of every message type)."""

from __future__ import annotations

import re
import subprocess

import pytest

from .conftest import REPO

pytestmark = pytest.mark.ros

PY = str(REPO / ".venv" / "bin" / "python")
HELPER = str(REPO / "tests" / "recording" / "ros_helpers.py")


def nl(env, *args, timeout=60) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "neuroloop_nodes.tools.nl_cli", *args], env=env, capture_output=True, text=True,
                          timeout=timeout, cwd=REPO)


def test_topic_list_echo_hz_and_node_list_on_a_running_graph(start_node, ros_env, tmp_path):
    # the helper publishes once every topic has a subscriber: a recorder subscribes to them all
    rec = start_node("recorder", "--ros-args", "-p", f"output_dir:={tmp_path / 'bag'}", "-p", "regex:=^/t/")
    rec.wait_for("ready", 60)
    # every neuroloop_msgs type + a best-effort String, 20 Hz each, until stopped
    pub = start_node("publisher", cmd=[PY, HELPER, "publish", "--prefix", "/t", "--count", "0", "--rate", "20"])
    pub.wait_for("matched", 40)

    out = nl(ros_env, "topic", "list", "-t")
    assert out.returncode == 0, out.stderr
    for k, v in TYPES.items():
        assert f"/t/{k} [{v}]" in out.stdout, out.stdout
    assert "/rosout" not in out.stdout
    out = nl(ros_env, "node", "list")
    assert {"/rec_test_publisher", "/recorder"} <= set(out.stdout.split()), out.stdout
    assert "/nl_introspect" not in out.stdout

    out = nl(ros_env, "topic", "echo", "/t/FnirsWindow", "--once")
    assert out.returncode == 0, out.stderr
    text = out.stdout
    assert "participant: '002'" in text and "n_samples: 21" in text and "feature_spec_id:" in text
    assert re.search(r"samples: \[[-\d.e, ]+\.\.\.\] \(168 values\)", text), text  # 21 x 8, shortened
    assert "recording_stamp:\n  sec: 1726337742" in text and text.rstrip().endswith("---")
    out = nl(ros_env, "topic", "echo", "/t/NeuralFeedback", "-n", "2")
    assert out.stdout.count("---") == 2 and "class_probabilities: [0.125, 0.125, 0.75]" in out.stdout, out.stdout

    out = nl(ros_env, "topic", "hz", "/t/chatter", "--duration", "3")  # best effort
    assert out.returncode == 0, out.stderr
    rates = [float(r) for r in re.findall(r"average rate: ([\d.]+)", out.stdout)]
    assert rates and abs(rates[-1] - 20.0) <= 0.2 * 20.0, out.stdout
    out = nl(ros_env, "topic", "hz", "/t/Episode", "--duration", "2")  # reliable
    rates = [float(r) for r in re.findall(r"average rate: ([\d.]+)", out.stdout)]
    assert rates and abs(rates[-1] - 20.0) <= 0.2 * 20.0, out.stdout

    out = nl(ros_env, "topic", "echo", "/t/nothing_here", "--spin-time", "1")
    assert out.returncode != 0 and "no publisher of /t/nothing_here" in out.stderr
    pub.stop()
    assert rec.stop() == 0


TYPES = {"FnirsWindow": "neuroloop_msgs/msg/FnirsWindow", "NeuralFeedback": "neuroloop_msgs/msg/NeuralFeedback",
         "Episode": "neuroloop_msgs/msg/Episode", "PolicyWeights": "neuroloop_msgs/msg/PolicyWeights",
         "LearnerStatus": "neuroloop_msgs/msg/LearnerStatus", "chatter": "std_msgs/msg/String"}
