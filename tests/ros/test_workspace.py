"""The workspace: interfaces over real DDS, ament-index resolution, clean exits, clear errors."""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
from pathlib import Path

import pytest

from .conftest import INSTALL, REPO

pytestmark = pytest.mark.ros

GRAPH_NODES = ["fnirs_replay", "decoder", "sim", "learner", "recorder"]  # launch/loop.graph.yaml
NODES = GRAPH_NODES + ["viz"]


def test_every_message_type_crosses_dds_between_two_processes(start_node, tmp_path):
    report = tmp_path / "report.json"
    listener = start_node("interface_probe", "--ros-args", "-p", "role:=listener", "-p", f"report:={report}")
    talker = start_node("interface_probe", "--ros-args", "-p", "role:=talker")
    assert talker.wait(60) == 0, talker.output()
    assert listener.wait(60) == 0, listener.output()
    r = json.loads(report.read_text())
    assert r["matches"] == {k: True for k in ["FnirsWindow", "NeuralFeedback", "Episode", "PolicyWeights", "LearnerStatus"]}
    # Spot-check values against what the talker set, independent of the probe's own comparison.
    w = r["received"]["FnirsWindow"]
    assert w["participant"] == "002" and w["window_index"] == 41 and w["n_samples"] == 21
    assert len(w["samples"]) == 21 * 8 and len(w["features"]) == 48 and w["channel_names"][2] == "L_O_DSphi"
    assert w["header"]["stamp"] == {"sec": 1726337742, "nanosec": 454374912}
    fb = r["received"]["NeuralFeedback"]
    assert fb["predicted_class"] == 2 and fb["confidence"] == 0.75 and math.isnan(fb["error_estimate"])
    assert fb["class_probabilities"] == [0.125, 0.125, 0.75] and fb["noise_applied"] is True
    ep = r["received"]["Episode"]
    assert ep["n_steps"] == 5 and len(ep["observations"]) == 6 * 25 and ep["successes"] == [False] * 3 + [True] * 2
    assert ep["source"] == 1 and ep["participant"] == "007" and ep["policy_version"] == 12
    pw = r["received"]["PolicyWeights"]
    assert pw["env_steps"] == 123456789012 and pw["parameters"] == [i * 0.5 for i in range(8)]
    st = r["received"]["LearnerStatus"]
    assert st["augmentation"] == "q_augmentation" and st["messages_rejected"] == 3
    assert r["service_request"] == {"n_episodes": 25, "policy_version": 12, "seed": 1000}


@pytest.mark.parametrize("name", NODES + ["interface_probe", "neuroloop"])
def test_executables_resolve_through_the_ament_index(ros_env, name):
    code = (
        "from ament_index_python.packages import get_package_prefix;"
        "print(get_package_prefix('neuroloop_nodes'))"
    )
    prefix = Path(subprocess.run([str(REPO / ".venv/bin/python"), "-c", code], env=ros_env,
                                 capture_output=True, text=True, check=True).stdout.strip())
    assert prefix == INSTALL / "neuroloop_nodes"
    exe = prefix / "lib" / "neuroloop_nodes" / name
    assert exe.is_file() and os.access(exe, os.X_OK)
    # Our `ros2 run` equivalent finds the same file.
    out = subprocess.run([str(REPO / ".venv/bin/python"), "-c",
                          f"from neuroloop_nodes.tools.nl_cli import resolve_executable as r; print(r('neuroloop_nodes', '{name}'))"],
                         env=ros_env, capture_output=True, text=True, check=True).stdout.strip()
    assert Path(out) == exe


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("name", NODES)
def test_nodes_exit_cleanly_on_signals(start_node, node_args, name, sig):
    node = start_node(name, "--ros-args", *node_args[name])
    node.wait_for(r"ready", timeout=60)
    assert node.stop(sig) == 0, node.output()
    assert "Traceback" not in node.output()


def test_nl_run_passes_ros_args(start_node, node_args):
    node = start_node("decoder", cmd=[str(REPO / "nl"), "run", "neuroloop_nodes", "decoder",
                                      "--ros-args", *node_args["decoder"], "-p", "noise_tau:=0.25", "-r", "__node:=my_decoder"])
    node.wait_for(r"\[my_decoder\].*ready.*noise_tau 0.25", timeout=60)
    assert node.stop() == 0


@pytest.mark.parametrize(
    "args, expected",
    [
        (["-p", "no_such_parameter:=1"], r"unknown parameter\(s\) for node 'decoder': no_such_parameter"),
        (["-p", "noise_tau:=high"], r"parameter 'noise_tau' must be a number, got 'high'"),
        (["-p", "noise_tau:=1.5"], r"parameter 'noise_tau' must be in \[0, 1\], got 1.5"),
        (["-p", "granularity:=fine"], r"parameter 'granularity' must be binary, ternary or continuous"),
        (["-p", "seed:=1.5"], r"parameter 'seed' must be an integer"),
        (["-p", "artifact:=/nonexistent/decoder"], r"parameter 'artifact': decoder artifact metadata not found"),
    ],
    ids=["unknown", "wrong-type", "out-of-range", "bad-choice", "float-for-int", "missing-artifact"],
)
def test_bad_parameters_get_a_clear_error(start_node, node_args, args, expected):
    node = start_node("decoder", "--ros-args", *node_args["decoder"], *args)
    assert node.wait(60) == 2, node.output()
    assert __import__("re").search(expected, node.output()), node.output()
    assert "Traceback" not in node.output()


def test_an_int_is_accepted_for_a_float_parameter(start_node, node_args):
    node = start_node("decoder", "--ros-args", *node_args["decoder"], "-p", "noise_tau:=1")
    node.wait_for(r"ready.*noise_tau 1.0", timeout=60)
    assert node.stop() == 0


def test_missing_build_says_which_command_fixes_it(tmp_path):
    # A copy of the front door beside no build behaves as a fresh clone would.
    shutil.copy(REPO / "nl", tmp_path / "nl")
    out = subprocess.run([str(tmp_path / "nl"), "run", "neuroloop_nodes", "learner"],
                         capture_output=True, text=True, env={**os.environ, "NEUROLOOP_VENV": str(tmp_path / "venv")})
    assert out.returncode == 1
    assert "scripts/setup.sh" in out.stderr


def test_unknown_executable_is_named(ros_env):
    out = subprocess.run([str(REPO / "nl"), "run", "neuroloop_nodes", "lerner"], capture_output=True, text=True, env=ros_env)
    assert out.returncode != 0
    assert "no executable 'lerner' in package 'neuroloop_nodes'" in out.stderr and "learner" in out.stderr


def _launched_graph(start_node, loop_assets, tmp_path):
    """./nl launch of the loop graph on the small test assets, once every node is ready."""
    import yaml

    from .graph import loop_yaml

    params = loop_yaml()
    params["fnirs_replay"]["ros__parameters"]["dataset_dir"] = str(loop_assets["dataset"])
    params["decoder"]["ros__parameters"].update(decoder="mlp", decoder_params="", artifact=str(loop_assets["artifact"]))
    params["learner"]["ros__parameters"]["run_dir"] = str(tmp_path / "run")
    params["recorder"]["ros__parameters"]["output_dir"] = str(tmp_path / "bag")
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    # --grace-s 60: the learner may be inside its step-0 evaluation (25 episodes, up to ~16 s on a busy
    # 2-core machine) when SIGINT comes; what is checked is that every node stops cleanly, not how fast
    launcher = start_node("launch", cmd=[str(REPO / "nl"), "launch", "--grace-s", "60", "neuroloop_nodes", "loop",
                                         f"params_file:={tmp_path / 'params.yaml'}"])
    for name in GRAPH_NODES:
        launcher.wait_for(rf"\[{name}\].*ready", timeout=90)
    return launcher


def test_launch_starts_the_whole_graph_and_stops_it(start_node, loop_assets, tmp_path):
    launcher = _launched_graph(start_node, loop_assets, tmp_path)
    assert launcher.stop(signal.SIGINT, timeout=90) == 0, launcher.output()
    assert "Traceback" not in launcher.output()


def test_a_killed_launcher_takes_its_nodes_with_it(start_node, loop_assets, tmp_path):
    """`kill -9` of ./nl launch (or ./nl up): its nodes, each in a session of its own, get SIGTERM from
    their parent-death signal instead of running on without it."""
    import time

    from .conftest import _descendants

    launcher = _launched_graph(start_node, loop_assets, tmp_path)
    nodes = [pid for pid in _descendants(launcher.proc.pid)
             if "neuroloop_nodes/lib" in Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")]
    assert len(nodes) >= len(GRAPH_NODES), nodes
    os.kill(launcher.proc.pid, signal.SIGKILL)
    launcher.proc.wait()
    deadline = time.monotonic() + 30
    try:
        while (alive := [p for p in nodes if Path(f"/proc/{p}").exists()
                         and Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"]):
            assert time.monotonic() < deadline, f"nodes {alive} still running 30 s after the launcher was killed"
            time.sleep(0.2)
    finally:  # orphans now: the harness can no longer find them under the launcher
        for pid in nodes:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def test_two_sims_feed_one_learner_through_the_launcher(start_node, loop_assets, tmp_path):
    """launch/loop_2sims.graph.yaml as real processes: the second sim (namespace /sim_1, its own seed
    stream) publishes on the shared episodes topic, the learner takes both sims' episodes and ends
    the run, and the launcher stops the graph when the learner is done."""
    import yaml

    from ..ros.test_loop import read_bag

    from .graph import loop_yaml

    params = loop_yaml()
    params["fnirs_replay"]["ros__parameters"].update(dataset_dir=str(loop_assets["dataset"]), participants="001")
    params["decoder"]["ros__parameters"].update(decoder="mlp", decoder_params="", artifact=str(loop_assets["artifact"]))
    params["learner"]["ros__parameters"].update(run_dir=str(tmp_path / "run"), total_steps=2000,
                                                **{"eval.every_steps": 100000, "eval.n_episodes": 2})
    params["recorder"]["ros__parameters"]["output_dir"] = str(tmp_path / "bag")
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    launcher = start_node("launch", cmd=[str(REPO / "nl"), "launch", "neuroloop_nodes", "loop_2sims",
                                         f"params_file:={tmp_path / 'params.yaml'}"])
    launcher.wait_for(r"\[sim_1_sim\].*ready: .*sim 2 of 2", timeout=90)
    assert launcher.wait(240) == 0, launcher.output()[-3000:]
    out = launcher.output()
    assert "Traceback" not in out and "sim 1 of 2" in out
    ids = sorted(e.episode_id for e in read_bag(tmp_path / "bag")["/episodes"])
    assert any(i % 2 == 0 for i in ids) and any(i % 2 == 1 for i in ids), ids
    assert len(ids) == len(set(ids))
    summary = (tmp_path / "run" / "summary.md").read_text()
    assert "episodes_redelivered: 0" in summary


def test_launch_rejects_unknown_arguments(ros_env):
    out = subprocess.run([str(REPO / "nl"), "launch", "neuroloop_nodes", "loop", "param_file:=x.yaml"],
                         capture_output=True, text=True, env=ros_env)
    assert out.returncode != 0 and "unknown launch argument(s) param_file" in out.stderr
