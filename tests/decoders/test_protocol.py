"""The Decoder protocol is the whole contract: the built-ins and a plugin offer it, and the code that
uses decoders asks only through it."""

import ast
import textwrap
from pathlib import Path

import numpy as np
import pytest

from neuroloop_nodes.data.loader import load_dataset
from neuroloop_nodes.decoders import protocol, registry
from neuroloop_nodes.decoders.evaluation import dataset_windows
from neuroloop_nodes.decoders.factory import build
from neuroloop_nodes.decoders.per_participant import PerParticipantDecoder
from neuroloop_nodes.decoders.protocol import (
    ConfiguredFactory,
    DatasetTrainedFactory,
    Decoder,
    FeatureDecoder,
    RoutingDecoder,
    SavedDecoder,
    TrainedFactory,
)

PKG = Path(protocol.__file__).resolve().parents[1]
# the modules that hold a decoder or its factory: they must not probe attributes the protocols do not declare
USERS = ("decoders/factory.py", "decoders/registry.py", "decoders/crossfit.py", "nodes/decoder_node.py")


@pytest.fixture(scope="module")
def ws(small_dataset):
    return dataset_windows(load_dataset(small_dataset[0], "passive"), stride=5)


@pytest.fixture(scope="module")
def trained(ws):
    lda = registry.create("lda", granularity="binary").fit(ws.features, ws.labels["binary"], groups=ws.participant)
    bundle = PerParticipantDecoder.fit_bundle(ws, "binary", "calibrated", "lda", calibration_fraction=0.3)
    return {"lda": lda, "per_participant": bundle}


def test_the_builtins_offer_what_the_node_and_registry_use(trained):
    mlp = registry.create("mlp", granularity="ternary")
    for dec in (mlp, *trained.values()):
        assert isinstance(dec, Decoder) and isinstance(dec, FeatureDecoder) and isinstance(dec, SavedDecoder)
    assert isinstance(trained["per_participant"], RoutingDecoder)
    assert not isinstance(trained["lda"], RoutingDecoder) and not isinstance(mlp, RoutingDecoder)
    for name in ("mlp", "lda", "per_participant"):
        factory = registry.factory_of(name)
        assert isinstance(factory, TrainedFactory) and factory.requires_artifact, name
    assert isinstance(registry.factory_of("lda"), ConfiguredFactory)
    assert isinstance(registry.factory_of("per_participant"), DatasetTrainedFactory)
    assert not isinstance(registry.factory_of("mlp"), DatasetTrainedFactory)
    # what FeatureDecoder promises is what the decoder reads: its own spec, normalised as it says
    lda = trained["lda"]
    assert lda.input_spec_id.startswith(lda.feature_spec.spec_id)
    x = np.zeros((3, lda.feature_spec.n_features))
    cls, conf, proba, err = lda.decode_batch(x)
    assert len(cls) == 3 and proba.shape == (3, 2) and np.isnan(err).all()


def _plugin_source() -> str:
    """The plugin the ROS plugin test installs (tests/ros/test_decoder_plugins.py PLUGIN): the same
    decoder, checked here against the protocols without ROS."""
    tree = ast.parse((Path(__file__).parents[1] / "ros" / "test_decoder_plugins.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "PLUGIN" for t in node.targets):
            return textwrap.dedent(node.value.args[0].value)
    raise AssertionError("tests/ros/test_decoder_plugins.py has no PLUGIN")


PLUGIN = _plugin_source()


def test_a_plugin_with_only_the_required_members_is_built_and_has_no_optional_capability():
    ns: dict = {}
    exec(compile(PLUGIN, "nl_test_plugin", "exec"), ns)
    registry.register("nl_threshold_protocol", ns["ThresholdDecoder"])
    dec = build("nl_threshold_protocol", "binary", params={"threshold": 0.5})
    assert isinstance(dec, Decoder)
    for capability in (FeatureDecoder, RoutingDecoder, SavedDecoder):
        assert not isinstance(dec, capability), capability.__name__
    factory = registry.factory_of("nl_threshold_protocol")
    assert not isinstance(factory, (TrainedFactory, ConfiguredFactory, DatasetTrainedFactory))
    np.testing.assert_array_equal(dec.decode_batch(np.array([[0.2], [0.9]]))[0], [0, 1])

    class NotADecoder:  # no decode_batch
        name = "broken"
        granularity = "binary"

        def __init__(self, granularity="binary"):
            pass

    registry.register("nl_broken_protocol", NotADecoder)
    with pytest.raises(Exception, match="lacks the Decoder protocol"):
        build("nl_broken_protocol", "binary")


def _declared() -> set[str]:
    names = set()
    for p in protocol.PROTOCOLS:
        for klass in p.__mro__:
            if klass.__module__ == protocol.__name__:
                names |= set(getattr(klass, "__annotations__", {})) | {k for k in vars(klass) if not k.startswith("_")}
    return names


def test_the_code_that_uses_decoders_probes_nothing_the_protocols_do_not_declare():
    declared = _declared()
    assert {"feature_spec", "normaliser", "input_spec_id", "decode_windows", "requires_artifact", "config_class",
            "train_from_dataset", "save", "load"} <= declared
    for rel in USERS:
        tree = ast.parse((PKG / rel).read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("getattr", "hasattr"):
                target = ast.unparse(node.args[0])
                attr = node.args[1].value if isinstance(node.args[1], ast.Constant) else None
                if any(word in target for word in ("decoder", "dec", "factory")):
                    pytest.fail(f"{rel}:{node.lineno}: {ast.unparse(node)} probes a decoder; ask with "
                                f"isinstance(..., <protocol>) (decoders/protocol.py), declaring {attr!r} there")
