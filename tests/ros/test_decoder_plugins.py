"""The decoder node makes its decoder from its name plus parameters, in the real node process.

A plugin from a tiny package this test writes (found through a .dist-info entry point in the
`neuroloop.decoders` group, on PYTHONPATH) is chosen by `decoder:` and decodes a window with no
artifact; LDA runs from an artifact and trained at start; a decoder that must be trained and
gets neither is refused naming the parameter.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from .conftest import REPO

pytestmark = pytest.mark.ros

PLUGIN = textwrap.dedent('''
    """A test decoder: class 1 when the first feature exceeds a threshold."""
    import numpy as np
    from neuroloop_nodes.types import Granularity

    class ThresholdDecoder:
        name = "nl_threshold"

        def __init__(self, granularity="binary", threshold=0.0):
            self.granularity = Granularity(granularity)
            self.threshold = float(threshold)

        def decode(self, x):
            raise NotImplementedError

        def decode_batch(self, x):
            x = np.atleast_2d(x)
            cls = (x[:, 0] > self.threshold).astype(np.int64)
            proba = np.stack([1.0 - cls, cls.astype(float)], axis=1)
            return cls, np.full(len(x), 0.9), proba, np.full(len(x), np.nan)
''')

# Publishes windows whose first feature is given, prints the feedback (decoder id, classes) as JSON.
CLIENT = textwrap.dedent('''
    import json, sys, time
    import numpy as np
    import rclpy
    from neuroloop_msgs.msg import FnirsWindow, NeuralFeedback
    from neuroloop_nodes.data.features import DEFAULT_SPEC
    from neuroloop_nodes.nodes.convert import f32
    from neuroloop_nodes.nodes.qos import TOPIC_FEEDBACK, TOPIC_WINDOWS, TRAINING_DATA

    firsts = json.loads(sys.argv[1])
    features = np.asarray(json.loads(sys.argv[2])) if len(sys.argv) > 2 else None
    meta = json.loads(sys.argv[3]) if len(sys.argv) > 3 else None  # per window: [source, participant, episode]
    rclpy.init()
    node = rclpy.create_node("plugin_client")
    got = []
    pub = node.create_publisher(FnirsWindow, TOPIC_WINDOWS, TRAINING_DATA)
    node.create_subscription(NeuralFeedback, TOPIC_FEEDBACK, got.append, TRAINING_DATA)
    deadline = time.monotonic() + 30
    while (pub.get_subscription_count() == 0 or node.count_publishers(TOPIC_FEEDBACK) == 0) and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    for i, v in enumerate(firsts):
        w = FnirsWindow()
        w.window_index, w.participant, w.episode_id, w.step_index = i, "live", -1, -1
        if meta is not None:
            w.source, w.participant, w.episode_id = meta[i][0], meta[i][1], meta[i][2]
        w.channel_names = list(DEFAULT_SPEC.channels)
        w.n_samples = DEFAULT_SPEC.window_samples
        w.samples = f32(np.zeros((w.n_samples, len(w.channel_names))))
        feats = features[i % len(features)].copy() if features is not None else np.zeros(DEFAULT_SPEC.n_features)
        feats[0] = v
        w.features, w.feature_spec_id = f32(feats), DEFAULT_SPEC.spec_id
        pub.publish(w)
    while len(got) < len(firsts) and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps({"decoder_id": sorted({m.decoder_id for m in got}),
                      "classes": [int(m.predicted_class) for m in sorted(got, key=lambda m: m.window_index)],
                      "errors": [float(m.error_estimate) for m in sorted(got, key=lambda m: m.window_index)]}))
''')


@pytest.fixture
def plugin_env(ros_env, tmp_path):
    """ros_env with a tiny decoder package (module + .dist-info with its entry point) on PYTHONPATH."""
    site = tmp_path / "plugin_site"
    (site / "nl_test_plugin").mkdir(parents=True)
    (site / "nl_test_plugin" / "__init__.py").write_text(PLUGIN)
    info = site / "nl_test_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: nl-test-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[neuroloop.decoders]\nnl_threshold = nl_test_plugin:ThresholdDecoder\n")
    env = dict(ros_env)
    env["PYTHONPATH"] = f"{site}:{env.get('PYTHONPATH', '')}"
    return env


def _client(env, firsts, features=None, timeout=60, meta=None):
    args = [json.dumps(firsts)] + ([json.dumps(np.asarray(features).tolist())] if features is not None else [])
    args += [json.dumps(meta)] if meta is not None else []
    r = subprocess.run([sys.executable, "-c", CLIENT, *args], env=env, capture_output=True, text=True,
                       timeout=timeout, cwd=REPO)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_a_plugin_decoder_is_chosen_by_name_and_decodes_without_an_artifact(start_node, plugin_env):
    node = start_node("decoder", "--ros-args", "-p", "decoder:=nl_threshold", "-p", "granularity:=binary",
                      "-p", "decoder_params:=threshold=0.5", env=plugin_env)
    node.wait_for(r"ready: nl_threshold \(binary\)", timeout=60)
    got = _client(plugin_env, [0.2, 0.9, 0.6, -3.0])
    assert got["decoder_id"] == ["nl_threshold"] and got["classes"] == [0, 1, 1, 0]  # its threshold: decoder_params
    assert node.stop() == 0 and "Traceback" not in node.output()


@pytest.mark.parametrize("given", [["-p", "decoder_params.threshold:=0.5"], ["-p", "decoder_params:=threshold=0.5"]])
def test_a_decoders_parameters_are_nested_keys_or_text(start_node, plugin_env, given):
    """Issue 38: decoder_params as nested keys (a parameters file's mapping, decoder_params.threshold to
    ROS) reach the decoder as the text form does; both at once is refused naming both."""
    node = start_node("decoder", "--ros-args", "-p", "decoder:=nl_threshold", "-p", "granularity:=binary", *given,
                      env=plugin_env)
    node.wait_for(r"ready: nl_threshold \(binary\)", timeout=60)
    assert _client(plugin_env, [0.2, 0.9, 0.6, -3.0])["classes"] == [0, 1, 1, 0]
    assert node.stop() == 0 and "Traceback" not in node.output()


def test_a_decoders_parameters_given_twice_are_refused(start_node, plugin_env):
    node = start_node("decoder", "--ros-args", "-p", "decoder:=nl_threshold", "-p", "granularity:=binary",
                      "-p", "decoder_params:=threshold=0.5", "-p", "decoder_params.threshold:=0.4", env=plugin_env)
    assert node.wait(60) == 2, node.output()
    assert "parameter 'decoder_params' is given twice" in node.output() and "decoder_params.threshold" in node.output()


def test_plugin_parameters_it_does_not_take_are_named(start_node, plugin_env):
    node = start_node("decoder", "--ros-args", "-p", "decoder:=nl_threshold", "-p", "granularity:=binary",
                      "-p", "decoder_params:=thresh=0.5", env=plugin_env)
    assert node.wait(60) == 2, node.output()
    assert "parameter 'decoder_params': decoder 'nl_threshold' cannot be made with ['thresh']" in node.output()


def test_a_decoder_that_must_be_trained_is_refused_without_artifact_or_dataset(start_node, ros_env):
    node = start_node("decoder", "--ros-args", "-p", "decoder:=lda", "-p", "granularity:=binary", env=ros_env)
    assert node.wait(60) == 2, node.output()
    assert "parameter 'artifact' is empty, and decoder 'lda' must be trained" in node.output()
    assert "parameter 'train_dataset'" in node.output() and "Traceback" not in node.output()
    unknown = start_node("decoder", "--ros-args", "-p", "decoder:=no_such_decoder", env=ros_env)
    assert unknown.wait(60) == 2 and "parameter 'decoder': unknown decoder 'no_such_decoder'" in unknown.output()


def test_lda_runs_in_the_node_from_an_artifact_and_trained_at_start(start_node, ros_env, small_dataset, tmp_path):
    from neuroloop_nodes.data.loader import load_dataset
    from neuroloop_nodes.decoders.evaluation import dataset_windows
    from neuroloop_nodes.decoders.registry import load_artifact
    from neuroloop_nodes.decoders.training import train_decoder_without

    art = train_decoder_without(small_dataset[0], "passive", "binary", {"001"}, tmp_path / "lda", decoder="lda")
    ws = dataset_windows(load_dataset(small_dataset[0], "passive"))
    feats = ws.features[ws.participant == "001"][:6]
    want = load_artifact(art).decode_batch(feats)[0].tolist()

    node = start_node("decoder", "--ros-args", "-p", "decoder:=lda", "-p", f"artifact:={art}",
                      "-p", "granularity:=binary")
    node.wait_for(r"ready: lda:lda \(binary\)", timeout=60)
    got = _client(ros_env, feats[:, 0].tolist(), feats)
    assert got["decoder_id"] == ["lda:lda"] and got["classes"] == want
    assert node.stop() == 0

    trained = start_node("decoder", "--ros-args", "-p", "decoder:=lda", "-p", "granularity:=binary",
                         "-p", f"train_dataset:={small_dataset[0]}", "-p", "train_exclude:=001")
    trained.wait_for(r"ready: lda \(binary\)", timeout=90)
    assert "training decoder 'lda' (binary)" in trained.output()
    got = _client(ros_env, feats[:, 0].tolist(), feats)
    assert got["decoder_id"] == ["lda"] and got["classes"] == want  # the same data and seed: the same model
    assert trained.stop() == 0

    wrong = start_node("decoder", "--ros-args", "-p", "decoder:=mlp", "-p", f"artifact:={art}",
                       "-p", "granularity:=binary")
    assert wrong.wait(60) == 2 and "holds a 'lda' decoder, but parameter 'decoder' is 'mlp'" in wrong.output()


def test_a_routed_decoder_reads_each_window_by_its_source(start_node, ros_env, tmp_path):
    """./nl up's default (issue 41): recorded windows by the bundle's member, the participant's by its
    sequence decoder with the episode's earlier windows, in the node as offline."""
    from neuroloop_nodes.data.features import DEFAULT_SPEC
    from neuroloop_nodes.decoders.lda import LDADecoder
    from neuroloop_nodes.decoders.routed import RoutedDecoder
    from neuroloop_nodes.decoders.sequence import SequenceDecoder, fit_ridge, stack_lags

    rng = np.random.default_rng(0)
    x = rng.standard_normal((200, DEFAULT_SPEC.n_features))
    y = np.clip(0.5 + 0.3 * x[:, 0] + 0.05 * rng.standard_normal(200), 0, 1)
    recorded = LDADecoder(granularity="continuous").fit(x, y)
    ridge = fit_ridge(stack_lags(x, np.repeat(np.arange(40), 5), 2), 1 - y)
    seq = SequenceDecoder("continuous", 2, {"005": ridge}, ridge)
    rec_path, seq_path = recorded.save(tmp_path / "bundle"), seq.save(tmp_path / "seq")
    art = RoutedDecoder(recorded, seq, str(rec_path.with_suffix("")), str(seq_path.with_suffix(""))).save(tmp_path / "routed")
    feats = x[:6].astype(np.float32).astype(np.float64)  # as the message carries them
    meta = [[0, "001", 3], [1, "005", 7], [1, "005", 7], [0, "002", 3], [1, "005", 7], [1, "005", 8]]
    src, who, eps = zip(*meta)
    fresh = RoutedDecoder(recorded, SequenceDecoder("continuous", 2, seq.members, seq.everyone))
    want = fresh.decode_sources(feats, list(src), list(who), list(eps), ["s"] * 6, [0.0] * 6)[3]
    node = start_node("decoder", "--ros-args", "-p", "decoder:=routed", "-p", f"artifact:={art.with_suffix('')}",
                      "-p", "granularity:=continuous")
    node.wait_for(r"ready: routed:routed \(continuous\)", timeout=60)
    got = _client(ros_env, feats[:, 0].tolist(), feats, meta=meta)
    np.testing.assert_allclose(got["errors"], want, rtol=1e-4, atol=1e-5)
    assert node.stop() == 0 and "Traceback" not in node.output()
