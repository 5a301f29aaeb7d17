"""The graph description both launchers read: namespaces, a second instance's parameters."""

from pathlib import Path

import pytest
import yaml

from neuroloop_nodes.tools.graph import GraphError, load_graph

REPO = Path(__file__).resolve().parents[2]
LAUNCH = REPO / "neuroloop_nodes" / "launch"


def test_the_two_sim_graph_gives_the_second_sim_its_namespace_section_and_index(tmp_path):
    params = yaml.safe_load((REPO / "neuroloop_nodes/config/loop.yaml").read_text())
    params["sim"]["ros__parameters"]["noise_eps"] = 0.3
    pf = tmp_path / "params.yaml"
    pf.write_text(yaml.safe_dump(params))
    _, nodes = load_graph(LAUNCH / "loop_2sims.graph.yaml", {"params_file": str(pf)}, lambda pkg: REPO / pkg)
    by_label = {n.label: n for n in nodes}
    assert set(by_label) == {"recorder", "learner", "decoder", "sim", "sim_1_sim", "fnirs_replay"}
    second = by_label["sim_1_sim"]
    args = second.ros_args()
    assert args[args.index("__ns:=/sim_1") - 1] == "-r"
    # the sim section of the params file reaches the namespaced node; its own parameters win
    assert second.parameters["noise_eps"] == 0.3 and second.parameters["max_inflight_episodes"] == params["sim"]["ros__parameters"]["max_inflight_episodes"] == 32
    assert (second.parameters["sim_index"], second.parameters["n_sims"]) == (1, 2)
    assert "episodes:=/episodes" in args and "policy_weights:=/policy_weights" in args
    assert by_label["learner"].parameters == {"n_sims": 2}
    assert by_label["sim"].parameters == {"n_sims": 2, "sim_index": 0} and not by_label["sim"].namespace


def test_two_nodes_with_one_name_and_namespace_are_refused(tmp_path):
    g = tmp_path / "g.graph.yaml"
    g.write_text(yaml.safe_dump({"nodes": [{"package": "p", "executable": "sim", "name": "sim"},
                                           {"package": "p", "executable": "sim", "name": "sim"}]}))
    with pytest.raises(GraphError, match="share a name and namespace"):
        load_graph(g, {}, lambda pkg: tmp_path)


def test_a_params_section_without_a_params_file_is_named(tmp_path):
    g = tmp_path / "g.graph.yaml"
    g.write_text(yaml.safe_dump({"nodes": [{"package": "p", "executable": "sim", "name": "sim", "namespace": "/a",
                                            "params_section": "sim", "params_file": str(tmp_path / "missing.yaml")}]}))
    with pytest.raises(GraphError, match="node a_sim: params_section 'sim' needs a params_file"):
        load_graph(g, {}, lambda pkg: tmp_path)
