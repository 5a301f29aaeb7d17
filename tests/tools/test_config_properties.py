"""Property-based: every parameter parser meets values nobody wrote down. Each node's config and the
learner's (dotted keys, any value of any type), ``decoder_params`` text and the graph YAML either
parse or raise the project's own error naming the parameter (or file); nothing else escapes."""

from __future__ import annotations

import dataclasses
import typing

import pytest
import yaml
from hypothesis import example, given, settings
from hypothesis import strategies as st

from neuroloop_nodes.agent.config import LearnerConfig
from neuroloop_nodes.configbase import ConfigError, ConfigSection
from neuroloop_nodes.decoders.registry import parse_decoder_params
from neuroloop_nodes.recording.player_config import BagPlayerConfig
from neuroloop_nodes.nodes.decoder_node import DecoderNodeConfig
from neuroloop_nodes.nodes.replay_params import FnirsReplayNodeConfig
from neuroloop_nodes.nodes.learner_params import LearnerNodeConfig
from neuroloop_nodes.recording.recorder_config import RecorderNodeConfig
from neuroloop_nodes.sim.sim_config import SimNodeConfig
from neuroloop_nodes.nodes.viz_node import VizNodeConfig
from neuroloop_nodes.tools.graph import GraphError, load_graph

CONFIGS = [LearnerConfig, LearnerNodeConfig, FnirsReplayNodeConfig, DecoderNodeConfig, SimNodeConfig,
           RecorderNodeConfig, BagPlayerConfig, VizNodeConfig]

scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**12, 10**12), st.floats(allow_nan=True, allow_subnormal=False),
                    st.text(max_size=12))
values = st.recursive(scalars, lambda c: st.one_of(st.lists(c, max_size=4), st.dictionaries(st.text(max_size=6), c,
                                                                                              max_size=3)),
                      max_leaves=6)


def dotted_keys(cls, prefix=""):
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        h = hints[f.name]
        if isinstance(h, type) and issubclass(h, ConfigSection):
            yield prefix + f.name
            yield from dotted_keys(h, prefix + f.name + ".")
        else:
            yield prefix + f.name


def nest(key: str, value):
    d: dict = {}
    node = d
    parts = key.split(".")
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value
    return d


@settings(max_examples=300, deadline=None)
@example(cls=LearnerConfig, key="ddpg", value=5)  # found by hypothesis: a section given a scalar raised TypeError
@example(cls=LearnerConfig, key="profile", value=[])  # found by hypothesis: an unhashable profile raised TypeError
@given(cls=st.sampled_from(CONFIGS), key=st.data(), value=values)
def test_any_value_of_any_parameter_parses_or_names_it(cls, key, value):
    if not isinstance(key, str):
        key = key.draw(st.one_of(st.sampled_from(sorted(dotted_keys(cls))), st.text(min_size=1, max_size=10)))
    try:
        cls.from_dict(nest(key, value))
    except ConfigError as exc:
        # the key given, or (a config whose defaults need a value, e.g. the bag player's bag) the one missing
        names = {key.split(".")[0], key.split(".")[-1], *(k.split(".")[-1] for k in dotted_keys(cls))}
        assert any(n in str(exc) for n in names), (key, str(exc))


@settings(max_examples=200, deadline=None)
@given(text=st.one_of(st.text(max_size=40), st.builds(lambda k, v: f"{k}={v}", st.text(max_size=8), st.text(max_size=8))))
def test_decoder_params_parse_or_name_the_parameter(text):
    try:
        out = parse_decoder_params(text)
    except ConfigError as exc:
        assert "decoder_params" in str(exc)
        return
    assert isinstance(out, dict)


graph_docs = st.one_of(values, st.fixed_dictionaries(
    {"arguments": st.one_of(values, st.dictionaries(st.text(max_size=6), st.one_of(values, st.fixed_dictionaries(
        {"default": scalars})), max_size=2)),
     "nodes": st.one_of(values, st.lists(st.one_of(values, st.fixed_dictionaries(
         {"package": st.just("neuroloop_nodes"), "executable": st.text(max_size=6), "name": st.text(max_size=6)},
         optional={"parameters": values, "remappings": values, "params_file": scalars, "namespace": scalars,
                   "required": scalars, "delay_s": scalars})), max_size=3))}))


@settings(max_examples=200, deadline=None)
@example(doc=[1, 2])  # found by hypothesis: a YAML list raised AttributeError
@given(doc=graph_docs)
def test_a_graph_description_loads_or_names_the_file(tmp_path_factory, doc):
    path = tmp_path_factory.mktemp("g") / "x.graph.yaml"
    path.write_text(yaml.safe_dump(doc))
    try:
        _, nodes = load_graph(path, {}, lambda pkg: "/share")
    except GraphError as exc:
        assert str(path) in str(exc)
        return
    assert nodes


def test_invalid_yaml_graph_names_the_file(tmp_path):
    path = tmp_path / "bad.graph.yaml"
    path.write_text("nodes: [a, {b: ")
    with pytest.raises(GraphError, match=r"bad\.graph\.yaml: not valid YAML"):
        load_graph(path, {}, lambda pkg: "/share")
