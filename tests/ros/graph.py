"""The loop graph's parameters and processes, as the ROS tests start them (./nl up's loop.yaml and lsl.yaml
with the small test assets)."""

from __future__ import annotations

from pathlib import Path

import yaml

from .conftest import REPO, NodeProcess


def loop_yaml() -> dict:
    """./nl up's loop.yaml, its simulated participant the one the small test assets (generator v2, a
    ternary decoder) can replay: the recorded participant 001, not the default's causal 005."""
    params = yaml.safe_load((REPO / "neuroloop_nodes/config/loop.yaml").read_text())
    params["/**"]["ros__parameters"]["granularity"] = "ternary"  # the loop_assets decoder is ternary
    params["fnirs_replay"]["ros__parameters"].update(participant_model="recorded", participant="001")
    return params


def write_params(tmp_path: Path, assets: dict, run_dir: Path, bag_dir: Path, **learner) -> Path:
    params = loop_yaml()
    params["fnirs_replay"]["ros__parameters"].update(dataset_dir=str(assets["dataset"]), participants="001")
    params["decoder"]["ros__parameters"].update(artifact=str(assets["bundle"]))  # loop.yaml's per_participant
    lp = params["learner"]["ros__parameters"]
    lp.update({"run_dir": str(run_dir), "total_steps": 2500, "eval.every_steps": 1250, "eval.n_episodes": 5,
               "checkpoint_period_s": 2.0, "log_feedback": True, "resume": True,
               "eval.stop_at_success": 0.0,  # feedback.mode decoded: loop.yaml's loop-wide setting
               # the feedback applied, as augmentation.condition q_augmentation turns it on: the graph's whole
               # path (./nl up's default is the Baseline with the feedback decoded and shown, not applied)
               "augmentation.condition": "q_augmentation"})
    lp.update(learner)
    params["recorder"]["ros__parameters"].update(output_dir=str(bag_dir), flush_interval_s=0.2)
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(params))
    return path


class Graph:
    """The five nodes as processes, started in the order a launch would."""

    def __init__(self, start_node, params: Path, names=("recorder", "learner", "decoder", "sim", "fnirs_replay")):
        self.nodes: dict[str, NodeProcess] = {}
        self.start_node, self.params = start_node, params
        for n in names:
            self.start(n)
        for n in names:
            self.nodes[n].wait_for("ready", timeout=90)

    def start(self, name: str) -> NodeProcess:
        self.nodes[name] = self.start_node(name, "--ros-args", "--params-file", str(self.params))
        return self.nodes[name]


def _short_live_run(tmp_path: Path, params: dict) -> Path:
    """A live-path parameters file for a short run (2,500 env steps, one 2-episode evaluation) in tmp_path."""
    params["learner"]["ros__parameters"].update({
        "run_dir": str(tmp_path / "run"), "total_steps": 2500, "eval.every_steps": 2500, "eval.n_episodes": 2,
        "feedback.wait_s": 3.0, "log_feedback": True})
    params["recorder"]["ros__parameters"]["output_dir"] = str(tmp_path / "bag")
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(params))
    return path


def snirf_lsl_params(tmp_path: Path, recording: Path, channel_map: Path, decoder: Path) -> Path:
    """The live graph with a lab's own device: a SNIRF session of its montage played over LSL through
    its channel map, decoded by the decoder trained on its other sessions (issue 37)."""
    from neuroloop_nodes.tools.prepare import merge_params

    params = merge_params(loop_yaml(), yaml.safe_load((REPO / "neuroloop_nodes/config/lsl.yaml").read_text()))
    params["/**"]["ros__parameters"]["granularity"] = "binary"
    params["decoder"]["ros__parameters"].update(decoder="lda", artifact=str(decoder))
    params["fnirs_replay"]["ros__parameters"].update(rate_factor=4.0, lsl_stream="nl-test-montage",
                                                     decoder_artifact=str(decoder), participant="p2")
    params["lsl_player"]["ros__parameters"].update(dataset_dir=str(recording), channel_map=str(channel_map),
                                                   rate_factor=4.0, stream_name="nl-test-montage")
    return _short_live_run(tmp_path, params)


def lsl_params(tmp_path: Path, assets: dict) -> Path:
    from neuroloop_nodes.tools.prepare import merge_params

    params = merge_params(loop_yaml(), yaml.safe_load((REPO / "neuroloop_nodes/config/lsl.yaml").read_text()))
    params["/**"]["ros__parameters"]["granularity"] = "ternary"  # the loop_assets decoder is ternary
    params["decoder"]["ros__parameters"]["artifact"] = str(assets["artifact"])  # lsl.yaml's decoder: mlp
    # 4x: the stream's clock runs 4x real time, so the delay and the windows' spacing shrink with it
    params["fnirs_replay"]["ros__parameters"].update(dataset_dir=str(assets["dataset"]), rate_factor=4.0,
                                                     lsl_stream="nl-test-loop")
    params["lsl_player"]["ros__parameters"].update(dataset_dir=str(assets["dataset"]), participant="001",
                                                   rate_factor=4.0, stream_name="nl-test-loop")
    return _short_live_run(tmp_path, params)
