"""One message of every neuroloop_msgs type with distinctive field values: what `./nl doctor` sends
across DDS (nodes/interface_probe.py), and the equality it checks them with."""

from __future__ import annotations

import json
import math

import numpy as np

from neuroloop_msgs.msg import Episode, FnirsWindow, LearnerStatus, NeuralFeedback, PolicyWeights
from neuroloop_nodes.nodes.convert import episode_to_msg, f32
from neuroloop_nodes.types import Episode as CoreEpisode


def samples() -> dict[str, object]:
    """One message of every type with distinctive, non-default field values."""
    rng = np.random.default_rng(7)
    w = FnirsWindow()
    w.header.stamp.sec, w.header.stamp.nanosec = 1726337742, 454374912
    w.recording_stamp.sec, w.recording_stamp.nanosec = 1726337742, 454374912
    w.header.frame_id = "fnirs"
    w.participant, w.interaction_task = "002", FnirsWindow.TASK_ACTIVE
    w.window_index, w.episode_id, w.step_index = 41, 3, 17
    w.channel_names = ["L_O_DSI", "L_D_DSI", "L_O_DSphi", "L_D_DSphi", "R_O_DSI", "R_D_DSI", "R_O_DSphi", "R_D_DSphi"]
    w.n_samples = 21
    w.samples = f32(rng.normal(size=(21, 8)))
    w.sample_times = f32(np.linspace(-4.0, 0.0, 21))
    w.features = f32(rng.normal(size=48))
    w.feature_spec_id = "stats6-w21-c8"
    w.labels_known, w.binary_label, w.ternary_label, w.continuous_label = True, 1, 2, 0.625
    w.synthetic = True

    fb = NeuralFeedback()
    fb.header.stamp = w.header.stamp
    fb.window_index, fb.participant, fb.episode_id, fb.step_index = 41, "002", 3, 17
    fb.granularity, fb.predicted_class, fb.confidence = NeuralFeedback.GRANULARITY_TERNARY, 2, 0.75
    fb.class_probabilities = f32([0.125, 0.125, 0.75])
    fb.error_estimate = float("nan")
    fb.decoder_id, fb.decode_latency_ms, fb.noise_applied = "mlp:abc123", 0.5, True

    t = 5
    ep = CoreEpisode(
        obs=rng.normal(size=(t + 1, 25)).astype(np.float32),
        achieved_goal=rng.normal(size=(t + 1, 3)).astype(np.float32),
        desired_goal=np.array([1.25, 0.75, 0.5], np.float32),
        actions=rng.uniform(-1, 1, size=(t, 4)).astype(np.float32),
        rewards=np.array([-1, -1, -1, 0, 0], np.float32),
        successes=np.array([0, 0, 0, 1, 1], bool),
        episode_id=9, source="demonstration", participant="007",
        step_times=np.arange(t) * 0.04 + 100.0,
    )
    em = episode_to_msg(ep, Episode, policy_version=12)

    pw = PolicyWeights()
    pw.version, pw.env_steps = 12, 123456789012
    pw.architecture = json.dumps({"hidden": [256, 256, 256], "activation": "relu"})
    pw.parameter_names = ["l0.weight", "l0.bias"]
    pw.parameter_sizes = [6, 2]
    pw.parameter_shapes = "[[2, 3], [2]]"
    pw.parameters = f32(np.arange(8) * 0.5)
    pw.obs_mean, pw.obs_std = f32(np.zeros(25)), f32(np.ones(25))
    pw.goal_mean, pw.goal_std = f32([1.0, 0.5, 0.25]), f32([2.0, 2.0, 2.0])
    pw.clip_range = 5.0

    st = LearnerStatus()
    st.phase, st.augmentation, st.granularity = LearnerStatus.PHASE_INJECTING, "q_augmentation", "continuous"
    st.interaction_task, st.finetune_threshold = "passive", 0.25
    st.env_steps, st.injected_steps, st.episodes, st.updates, st.policy_version = 5000, 1200, 100, 50, 12
    st.last_eval_success, st.last_eval_return, st.last_eval_env_steps = 0.5, -25.5, 4000
    st.feedback_applied, st.feedback_missing, st.messages_rejected = 1100, 100, 3
    st.env_steps_per_second = 950.0
    return {"FnirsWindow": w, "NeuralFeedback": fb, "Episode": em, "PolicyWeights": pw, "LearnerStatus": st}


def equal(a, b) -> bool:
    """Field values equal, NaN equal to NaN (a round trip keeps a NaN a NaN)."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(equal(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(equal(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b
