"""The learner node's parameters through its parameter API: composed from the sections it uses, each described."""

from __future__ import annotations

import json
import subprocess

import pytest

from .conftest import REPO

pytestmark = pytest.mark.ros

DESCRIBE = r"""
import json, sys, rclpy
from rcl_interfaces.srv import DescribeParameters, ListParameters
rclpy.init()
n = rclpy.create_node("param_client")
def call(srv, name, req):
    c = n.create_client(srv, name)
    assert c.wait_for_service(timeout_sec=60), name
    f = c.call_async(req)
    rclpy.spin_until_future_complete(n, f, timeout_sec=30)
    return f.result()
names = list(call(ListParameters, "/learner/list_parameters", ListParameters.Request()).result.names)
descs = call(DescribeParameters, "/learner/describe_parameters", DescribeParameters.Request(names=names)).descriptors
print(json.dumps({d.name: d.description for d in descs}))
"""


def test_every_learner_parameter_is_described(start_node, node_args, ros_env, tmp_path):
    params = tmp_path / "loop.yaml"  # the loop-wide section reaches the learner through /**
    params.write_text("/**:\n  ros__parameters:\n    granularity: binary\n    seed: 7\n    interaction_task: active\n")
    learner = start_node("learner", "--ros-args", "--params-file", str(params), *node_args["learner"])
    learner.wait_for("ready", timeout=90)
    out = subprocess.run([str(REPO / ".venv/bin/python"), "-c", DESCRIBE], env=ros_env, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    descriptions = json.loads(out.stdout.strip().splitlines()[-1])
    assert learner.stop() == 0, learner.output()
    assert "ready: baseline / binary" in learner.output()
    ours = {k: v for k, v in descriptions.items() if k != "use_sim_time"}
    assert len(ours) > 40
    assert not [k for k, v in ours.items() if not v.strip()], "parameters without a description"
    # composed from what the node uses: no data-source keys, no in-process-only options
    for gone in ("demos.source", "demos.dataset_dir", "demos.granularity", "checkpoint_every_steps", "schedule.overlap"):
        assert gone not in ours
    assert {"granularity", "seed", "env_id", "finetune_threshold", "demo_episodes", "ddpg.gamma", "eval.every_steps",
            "checkpoint_period_s"} <= set(ours)
    assert "granularity" in ours["granularity"] and "discount" in ours["ddpg.gamma"]


def test_the_learner_node_refuses_a_hostile_checkpoint_in_a_sentence(start_node, ros_env, tmp_path):
    """issue 39: `-p resume:=true` on a checkpoint whose pickle would run code: exit 2, one sentence naming the
    file, nothing run, no advice to turn the safety off, nothing written into the run directory."""
    import pickle

    from tests.tools.test_entry_points import _Payload  # unpickling it would create the marker file

    run = tmp_path / "run"
    run.mkdir()
    marker = tmp_path / "PWNED"
    (run / "checkpoint.pt").write_bytes(pickle.dumps({"format": "neuroloop-learner-v1", "config": _Payload(marker)}))
    before = sorted(p.name for p in run.iterdir())
    learner = start_node("learner", "--ros-args", "-p", f"run_dir:={run}", "-p", "resume:=true")
    rc = learner.proc.wait(timeout=120)
    out = learner.output()
    assert rc == 2, out[-2000:]
    assert "Traceback" not in out and "weights_only" not in out, out[-2000:]
    assert "checkpoint.pt" in out and "resume" in out, out[-1000:]
    assert not marker.exists()
    assert sorted(p.name for p in run.iterdir()) == before  # no events.out.tfevents, no eval.csv
