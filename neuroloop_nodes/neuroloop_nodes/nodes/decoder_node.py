"""Decoder node: FnirsWindow -> NeuralFeedback (class + confidence per window).

The decoder is made from its registry name plus parameters
(``decoders.factory.build``): ``decoder`` (a built-in, ``mlp`` / ``lda``, or a plugin
from the ``neuroloop.decoders`` entry-point group), ``decoder_params`` (keyword arguments, "k=v,..." or
YAML/JSON), and ``artifact`` when its trained state comes from a file. Decoders that must be
trained (the built-ins) need an artifact or ``train_dataset`` (trained at start on it, without
``train_exclude``); a plugin that needs neither runs from its name alone. So a real-time
decoder replaces the MLP without touching any other node. If the artifact was trained on session-normalised
features (its ``normaliser``, data/features.py), the node keeps one causal
``SessionNormaliser`` per stream (participant, interaction task) and
normalises each window's features with it in arrival order, exactly as the
offline cross-fitting does; a window that already carries normalised
features (``feature_spec_id`` = the artifact's ``input_spec_id``; the
simulated participant's re-sent recorded windows) is used as it is. Decoder noise (label flip with probability
``noise_tau``, or Gaussian noise on the continuous error) is seeded.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np
from rclpy.node import Node

from neuroloop_msgs.msg import FnirsWindow, NeuralFeedback
from neuroloop_nodes.configbase import ConfigError, ConfigSection, check_enum, check_range
from neuroloop_nodes.data.features import DEFAULT_SPEC, SessionNormaliser, compute_features
from neuroloop_nodes.decoders import factory
from neuroloop_nodes.decoders.noise import flip_labels, perturb_errors
from neuroloop_nodes.decoders.protocol import FeatureDecoder, RoutingDecoder, StreamDecoder
from neuroloop_nodes.decoders.registry import parse_decoder_params  # noqa: F401 - ROS-free, also used by prepare
from neuroloop_nodes.decoders.routed import RoutedDecoder
from neuroloop_nodes.defaults import DECODER, GRANULARITY, INTERACTION_TASK
from neuroloop_nodes.nodes.common import declare_config, drain, run_node
from neuroloop_nodes.nodes.convert import GRANULARITY_CODE, TASK_CODE, f32, np32
from neuroloop_nodes.nodes.qos import TOPIC_FEEDBACK, TOPIC_WINDOWS, TRAINING_DATA
from neuroloop_nodes.types import Granularity


CONDITION_OF_TASK = {code: cond for cond, code in TASK_CODE.items()}  # FnirsWindow.interaction_task -> RW / RP


@dataclass
class DecoderNodeConfig(ConfigSection):
    decoder: str = DECODER  # registry name: mlp | lda | a plugin's entry-point name (neuroloop.decoders group)
    artifact: str = ""  # a saved decoder artifact (.skops/.json pair); needed by decoders that must be trained, unless train_dataset
    decoder_params: str = ""  # the decoder's keyword arguments: nested keys ({threshold: 0.3}) or text "threshold=0.3,name=x"
    train_dataset: str = ""  # no artifact: train the decoder at start on this dataset (fNIRS2RL layout)
    train_task: str = INTERACTION_TASK  # train_dataset: which recordings (passive | active | pooled)
    train_exclude: str = ""  # train_dataset: participants left out (comma-separated; the ones replayed)
    granularity: str = GRANULARITY  # binary | ternary | continuous; must match the artifact (loop-wide)
    noise_tau: float = 0.0  # label-flip probability (classifiers) / error noise std (continuous)
    seed: int = 0  # seed of the decoder noise (loop-wide)
    use_window_features: bool = True  # trust FnirsWindow.features when its feature_spec_id matches

    def validate(self) -> None:
        check_range("noise_tau", self.noise_tau, 0.0, 1.0)
        check_enum("granularity", self.granularity, Granularity)
        check_range("seed", self.seed, 0)


class DecoderNode(Node):
    def __init__(self) -> None:
        super().__init__("decoder")
        self.config = c = declare_config(self, DecoderNodeConfig, mapping="decoder_params")

        self._flip, self._perturb = flip_labels, perturb_errors
        params = parse_decoder_params(c.decoder_params)
        self.decoder = factory.build(c.decoder, c.granularity, c.artifact, params, c.train_dataset, c.train_task,
                                      c.train_exclude, log=self.get_logger().info)
        self.granularity = Granularity(self.decoder.granularity)  # a plugin may give the name
        got = self.granularity.value
        if got != c.granularity:
            raise ConfigError(f"parameter 'granularity' is {c.granularity!r} but decoder {c.decoder!r} "
                              f"({c.artifact or 'no artifact'}) decodes {got!r}")
        own = isinstance(self.decoder, FeatureDecoder)  # else: the default features, not normalised
        self.routes = isinstance(self.decoder, RoutingDecoder)  # asked once: a protocol check is slow per batch
        self.streams = isinstance(self.decoder, StreamDecoder)  # decodes with the windows of the episode before
        self.by_source = isinstance(self.decoder, RoutedDecoder)  # recorded windows and the participant's apart
        self.spec = self.decoder.feature_spec if own else DEFAULT_SPEC
        self.normaliser_spec = self.decoder.normaliser if own else None
        self.input_spec_id = self.decoder.input_spec_id if own else self.spec.spec_id
        self.normalisers: dict = {}  # (participant, interaction_task) -> SessionNormaliser
        self.decoder_id = f"{c.decoder}:{c.artifact.rsplit('/', 1)[-1]}" if c.artifact else c.decoder
        self.n_decoded = self.n_rejected = 0
        self.pub = self.create_publisher(NeuralFeedback, TOPIC_FEEDBACK, TRAINING_DATA)
        self.sub = self.create_subscription(FnirsWindow, TOPIC_WINDOWS, self.window_callback, TRAINING_DATA)
        self.get_logger().info(f"ready: {self.decoder_id} ({got}), noise_tau {c.noise_tau}, feature spec {self.spec.spec_id}")

    def _input(self, w: FnirsWindow) -> np.ndarray:
        """The (normalised, if the decoder wants it) features to decode; ValueError names the wrong field."""

        normalise = self.normaliser_spec is not None and self.normaliser_spec.method != "none"
        if normalise and len(w.features) and w.feature_spec_id == self.input_spec_id:
            x = np32(w.features).astype(np.float64)  # normalised at the source
            if x.size != self.spec.n_features:
                raise ValueError(f"field 'features' has {x.size} values, feature spec {self.spec.spec_id} has {self.spec.n_features}")
            if not np.all(np.isfinite(x)):
                raise ValueError("window contains NaN or inf")
            return x
        x = self._raw_input(w)
        x = x if x.ndim == 1 else compute_features(x.astype(np.float64), self.spec)
        if normalise:
            key = (w.participant, int(w.interaction_task))
            norm = self.normalisers.setdefault(key, SessionNormaliser(self.normaliser_spec))
            x = norm(x, w.header.stamp.sec + w.header.stamp.nanosec * 1e-9)
        return x

    def _raw_input(self, w: FnirsWindow) -> np.ndarray:
        if self.config.use_window_features and len(w.features) and w.feature_spec_id == self.spec.spec_id:
            x = np32(w.features)
            if x.size != self.spec.n_features:
                raise ValueError(f"field 'features' has {x.size} values, feature spec {self.spec.spec_id} has {self.spec.n_features}")
        else:
            n_ch = len(w.channel_names)
            if list(w.channel_names) != list(self.spec.channels):
                raise ValueError(f"field 'channel_names' is {list(w.channel_names)}, the decoder expects {list(self.spec.channels)}")
            if w.n_samples != self.spec.window_samples or len(w.samples) != w.n_samples * n_ch:
                raise ValueError(f"field 'samples' holds {len(w.samples)} values for n_samples={w.n_samples}; "
                                 f"the decoder expects {self.spec.window_samples} x {n_ch}")
            x = np32(w.samples).reshape(w.n_samples, n_ch)
        if not np.all(np.isfinite(x)):
            raise ValueError("window contains NaN or inf")
        return x

    def window_callback(self, first: FnirsWindow | None) -> None:
        """Decode this window and every other one already waiting, as one batch."""
        t0 = time.perf_counter()
        batch, inputs = [], []
        for w in ([first] if first is not None else []) + drain(self.sub):
            try:
                inputs.append(self._input(w))
                batch.append(w)
            except ValueError as exc:
                self.n_rejected += 1
                self.get_logger().warning(f"rejected window {w.window_index} ({w.participant}): {exc} "
                                          f"[{self.n_rejected} rejected so far]")
        if not batch:
            return
        if self.by_source or self.routes:
            stamps = [w.recording_stamp.sec + w.recording_stamp.nanosec * 1e-9 - self.spec.window_seconds for w in batch]
            sessions = [f"{w.participant}_{CONDITION_OF_TASK.get(int(w.interaction_task), '?')}" for w in batch]
        if self.by_source:
            classes, conf, proba, err = self.decoder.decode_sources(
                np.stack(inputs), [int(w.source) for w in batch], [w.participant for w in batch],
                [int(w.episode_id) for w in batch], sessions, stamps)
        elif self.streams:  # a sequence decoder: each window with those of its episode before it, in arrival order
            classes, conf, proba, err = self.decoder.decode_stream(np.stack(inputs), [w.participant for w in batch],
                                                                   [int(w.episode_id) for w in batch])
        elif self.routes:  # a per-participant bundle: route each window to its model
            classes, conf, proba, err = self.decoder.decode_windows(np.stack(inputs), [w.participant for w in batch],
                                                                    sessions, stamps)
        else:
            classes, conf, proba, err = self.decoder.decode_batch(np.stack(inputs))
        latency_ms = (time.perf_counter() - t0) * 1e3
        for w, cls, p, e, pr in zip(batch, classes, conf, err, proba):
            self.pub.publish(self._feedback(w, int(cls), float(p), float(e), pr, latency_ms))
        self.n_decoded += len(batch)
        if self.n_decoded // 1000 != (self.n_decoded - len(batch)) // 1000:
            self.get_logger().info(f"{self.n_decoded} windows decoded, {self.n_rejected} rejected")

    def close(self) -> None:
        """On shutdown, decode what DDS already delivered (run_node then waits for the acks)."""
        self.window_callback(None)

    def _feedback(self, w: FnirsWindow, cls: int, conf: float, err: float, proba, latency_ms: float) -> NeuralFeedback:
        c = self.config
        flipped = False
        if c.noise_tau > 0:
            # Noise is a function of (seed, window) alone: batching and replays give the same flips.
            rng = np.random.default_rng([c.seed, int(w.window_index)])
            if self.granularity.n_classes:
                new = int(self._flip(np.array([cls]), self.granularity.n_classes, c.noise_tau, rng)[0])
                flipped, cls = new != cls, new
            else:
                err, flipped = float(self._perturb(np.array([err]), c.noise_tau, rng)[0]), True
        fb = NeuralFeedback()
        fb.header.stamp = self.get_clock().now().to_msg()  # the loop clock; the window is window_index
        fb.window_index, fb.participant, fb.episode_id, fb.step_index = w.window_index, w.participant, w.episode_id, w.step_index
        fb.granularity = GRANULARITY_CODE[self.granularity.value]
        fb.predicted_class = int(cls)
        fb.confidence = float(conf)
        fb.class_probabilities = f32(proba)
        fb.error_estimate = float(err)
        fb.decoder_id = self.decoder_id
        fb.noise_applied = bool(flipped)
        fb.decode_latency_ms = float(latency_ms)
        return fb


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(DecoderNode, args))


if __name__ == "__main__":
    main()
