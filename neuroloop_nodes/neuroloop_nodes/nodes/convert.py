"""Conversions between core types (numpy) and neuroloop_msgs messages.

Large float arrays go through array('f', bytes) and np.frombuffer: rclpy's
fastest path, and it keeps ROS_PYTHON_CHECK_FIELDS happy.
"""

from __future__ import annotations

import json
import math
from array import array
from typing import Any

import numpy as np

from neuroloop_nodes.types import ACTION_DIM, DecodeResult, Episode, GOAL_DIM, Granularity, OBS_DIM

SOURCES = {"online": 0, "demonstration": 1, "evaluation": 2}
SOURCE_NAMES = {v: k for k, v in SOURCES.items()}


def f32(a) -> array:
    return array("f", np.ascontiguousarray(a, dtype=np.float32).ravel().tobytes())


def f64(a) -> array:
    return array("d", np.ascontiguousarray(a, dtype=np.float64).ravel().tobytes())


def np32(field) -> np.ndarray:
    return np.frombuffer(field, dtype=np.float32) if len(field) else np.zeros(0, np.float32)


TASK_CODE = {"RW": 0, "RP": 1}  # FnirsWindow.TASK_PASSIVE / TASK_ACTIVE
WINDOW_SOURCE_CODE = {"recording": 0, "participant": 1, "live": 2}  # FnirsWindow.SOURCE_*


def window_to_msg(w, msg_cls, stamp=None):
    """A source's WindowOut (sources/base.py) as an FnirsWindow."""
    m = msg_cls()
    if stamp is not None:
        m.header.stamp = stamp
    m.header.frame_id = "fnirs"
    t = float(w.recording_time)
    sec = int(math.floor(t))
    m.recording_stamp.sec, m.recording_stamp.nanosec = sec, min(int(round((t - sec) * 1e9)), 999_999_999)
    m.participant, m.interaction_task = str(w.participant), TASK_CODE.get(w.condition, 0)
    m.window_index, m.episode_id, m.step_index = int(w.index), int(w.episode_id), int(w.step_index)
    m.source = WINDOW_SOURCE_CODE[w.kind]
    m.channel_names = list(w.spec.channels)
    m.n_samples = int(w.samples.shape[0])
    m.samples = f32(w.samples)
    m.sample_times = f32(-(np.arange(m.n_samples)[::-1]) / w.spec.sample_rate_hz)
    m.features = f32(w.features)
    m.feature_spec_id = w.spec.spec_id
    m.labels_known = w.labels_known
    if m.labels_known:
        m.binary_label, m.ternary_label = int(w.labels["binary"]), int(w.labels["ternary"])
        m.continuous_label = float(w.labels["continuous"])
    m.synthetic = bool(w.synthetic)
    return m


class MessageError(ValueError):
    """An incoming message is malformed; the text names the field."""


def episode_to_msg(ep: Episode, msg_cls, stamp=None, policy_version: int = 0):
    msg = msg_cls()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.episode_id = int(ep.episode_id)
    msg.source = SOURCES[ep.source]
    msg.policy_version = int(policy_version)
    msg.participant = str(ep.participant)
    msg.n_steps = ep.n_steps
    msg.obs_dim, msg.goal_dim, msg.action_dim = OBS_DIM, GOAL_DIM, ACTION_DIM
    msg.observations = f32(ep.obs)
    msg.achieved_goals = f32(ep.achieved_goal)
    msg.desired_goal = f32(ep.desired_goal)
    msg.actions = f32(ep.actions)
    msg.rewards = f32(ep.rewards)
    msg.successes = [bool(s) for s in ep.successes]
    times = ep.step_times if ep.step_times is not None else np.arange(ep.n_steps, dtype=np.float64)
    msg.step_times = f64(times)
    return msg


def msg_to_episode(msg) -> Episode:
    """Rebuild an Episode; raises MessageError naming the bad field."""
    t = int(msg.n_steps)
    if (msg.obs_dim, msg.goal_dim, msg.action_dim) != (OBS_DIM, GOAL_DIM, ACTION_DIM):
        raise MessageError(
            f"Episode {msg.episode_id}: dims (obs, goal, action) = "
            f"({msg.obs_dim}, {msg.goal_dim}, {msg.action_dim}), expected ({OBS_DIM}, {GOAL_DIM}, {ACTION_DIM})"
        )
    if msg.source not in SOURCE_NAMES:
        raise MessageError(f"Episode {msg.episode_id}: field 'source' = {msg.source}, expected 0, 1 or 2")

    def arr(name: str, shape: tuple[int, ...]) -> np.ndarray:
        a = np32(getattr(msg, name))
        if a.size != int(np.prod(shape)):
            raise MessageError(f"Episode {msg.episode_id}: field '{name}' has {a.size} values, expected {shape}")
        return a.reshape(shape).copy()

    ep = Episode(
        obs=arr("observations", (t + 1, OBS_DIM)),
        achieved_goal=arr("achieved_goals", (t + 1, GOAL_DIM)),
        desired_goal=arr("desired_goal", (GOAL_DIM,)),
        actions=arr("actions", (t, ACTION_DIM)),
        rewards=arr("rewards", (t,)),
        successes=np.asarray(msg.successes, dtype=bool),
        episode_id=int(msg.episode_id),
        source=SOURCE_NAMES[msg.source],
        participant=msg.participant,
        step_times=np.frombuffer(msg.step_times, dtype=np.float64).copy() if len(msg.step_times) else None,
    )
    try:
        ep.validate(where=f"Episode message {msg.episode_id}")
    except ValueError as exc:
        raise MessageError(str(exc)) from None
    if np.any(np.abs(ep.actions) > 1.0 + 1e-6):
        raise MessageError(f"Episode {msg.episode_id}: field 'actions' out of range [-1, 1]")
    return ep


def msg_to_dict(msg) -> Any:
    """A JSON-friendly dict of any ROS message (recursive), for reports and tests."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {k: msg_to_dict(getattr(msg, k)) for k in msg.get_fields_and_field_types()}
    if isinstance(msg, (array, np.ndarray, list, tuple)):
        return [msg_to_dict(v) for v in msg]
    if isinstance(msg, (np.floating, float)):
        return float(msg)
    if isinstance(msg, (np.integer,)):
        return int(msg)
    if isinstance(msg, bytes):
        return list(msg)
    return msg


GRANULARITY_CODE = {"binary": 0, "ternary": 1, "continuous": 2}


def msg_to_decoded(msg, granularity: Granularity):
    """NeuralFeedback -> types.DecodeResult for a learner expecting ``granularity``;
    raises MessageError naming the bad field."""

    g, k = GRANULARITY_CODE[granularity.value], granularity.n_classes
    if msg.granularity != g:
        raise MessageError(f"field 'granularity' is {msg.granularity}, this learner expects {g} ({granularity.value})")
    if k and not 0 <= msg.predicted_class < k:
        raise MessageError(f"field 'predicted_class' is {msg.predicted_class}, expected 0..{k - 1}")
    if not (math.isfinite(msg.confidence) and 0.0 <= msg.confidence <= 1.0):
        raise MessageError(f"field 'confidence' is {msg.confidence}, expected [0, 1]")
    if not k and not (math.isfinite(msg.error_estimate) and 0.0 <= msg.error_estimate <= 1.0):
        raise MessageError(f"field 'error_estimate' is {msg.error_estimate}, expected [0, 1]")
    return DecodeResult(int(msg.predicted_class), float(msg.confidence), float(msg.error_estimate))


def actor_state_to_msg(state, msg_cls, stamp=None):
    """agent.learner.ActorState -> PolicyWeights."""
    msg = msg_cls()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.version = int(state.version)
    msg.env_steps = int(state.env_steps)
    msg.architecture = json.dumps({
        "kind": "neuroloop.agent.networks.Actor", "hidden": list(state.hidden), "activation": "relu",
        "obs_dim": state.obs_dim, "goal_dim": state.goal_dim, "action_dim": state.action_dim,
        "max_action": state.max_action,
    })
    msg.parameter_names = ["actor"]
    msg.parameter_sizes = [int(np.asarray(state.params).size)]
    msg.parameter_shapes = json.dumps([[int(np.asarray(state.params).size)]])
    msg.parameters = f32(state.params)
    msg.obs_mean, msg.obs_std = f32(state.obs_mean), f32(state.obs_std)
    msg.goal_mean, msg.goal_std = f32(state.goal_mean), f32(state.goal_std)
    msg.clip_range = float(state.clip)
    return msg


def msg_to_actor_state(msg):
    """PolicyWeights -> agent.learner.ActorState; raises MessageError naming the bad field."""
    # lazy: agent.learner loads torch; importing this module does not
    from neuroloop_nodes.agent.learner import ActorState

    try:
        arch = json.loads(msg.architecture)
        hidden = tuple(int(h) for h in arch["hidden"])
        dims = int(arch["obs_dim"]), int(arch["goal_dim"]), int(arch["action_dim"])
        max_action = float(arch["max_action"])
    except (ValueError, KeyError, TypeError) as exc:
        raise MessageError(f"PolicyWeights v{msg.version}: field 'architecture' is not a valid description ({exc})") from None
    o, g, a = dims
    sizes = [o + g] + list(hidden) + [a]
    expected = sum(sizes[i] * sizes[i + 1] + sizes[i + 1] for i in range(len(sizes) - 1))
    params = np32(msg.parameters).copy()
    if params.size != expected:
        raise MessageError(f"PolicyWeights v{msg.version}: field 'parameters' has {params.size} values, "
                           f"the architecture needs {expected}")
    if not np.all(np.isfinite(params)):
        raise MessageError(f"PolicyWeights v{msg.version}: field 'parameters' contains NaN or inf")
    norms = {}
    for name, n in (("obs_mean", o), ("obs_std", o), ("goal_mean", g), ("goal_std", g)):
        v = np32(getattr(msg, name)).copy()
        if v.size != n:
            raise MessageError(f"PolicyWeights v{msg.version}: field '{name}' has {v.size} values, expected {n}")
        norms[name] = v
    return ActorState(version=int(msg.version), env_steps=int(msg.env_steps), params=params, hidden=hidden,
                      obs_dim=o, goal_dim=g, action_dim=a, max_action=max_action, clip=float(msg.clip_range), **norms)
