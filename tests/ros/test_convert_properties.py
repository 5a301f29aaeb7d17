"""Property-based: the ROS message converters. A round trip is the identity on every valid episode,
policy and feedback; a message with inconsistent or out-of-range fields raises MessageError naming
the field, never anything else."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from neuroloop_msgs.msg import Episode as EpisodeMsg
from neuroloop_msgs.msg import NeuralFeedback, PolicyWeights
from neuroloop_nodes.agent.learner import ActorState
from neuroloop_nodes.nodes.convert import (MessageError, actor_state_to_msg, episode_to_msg, msg_to_actor_state,
                                           msg_to_decoded, msg_to_episode)
from neuroloop_nodes.types import ACTION_DIM, GOAL_DIM, OBS_DIM, Episode, Granularity

SETTINGS = settings(max_examples=60, deadline=None)
finite = st.floats(-1e6, 1e6, width=32, allow_subnormal=False)


@st.composite
def episodes(draw):
    t = draw(st.integers(1, 60))
    arr = lambda shape, el=finite: draw(hnp.arrays(np.float32, shape, elements=el))  # noqa: E731
    times = np.cumsum(draw(hnp.arrays(np.float64, t, elements=st.floats(1e-3, 10.0, allow_subnormal=False)))) + draw(st.floats(0, 1e9, allow_subnormal=False))
    return Episode(obs=arr((t + 1, OBS_DIM)), achieved_goal=arr((t + 1, GOAL_DIM)), desired_goal=arr((GOAL_DIM,)),
                   actions=arr((t, ACTION_DIM), st.floats(-1, 1, width=32, allow_subnormal=False)), rewards=arr((t,)),
                   successes=draw(hnp.arrays(bool, t)), episode_id=draw(st.integers(-2**62, 2**62)),
                   source=draw(st.sampled_from(["online", "demonstration", "evaluation"])),
                   participant=draw(st.text(max_size=8)), step_times=times)


@SETTINGS
@given(ep=episodes())
def test_an_episode_round_trip_is_the_identity(ep):
    back = msg_to_episode(episode_to_msg(ep, EpisodeMsg))
    for name in ("obs", "achieved_goal", "desired_goal", "actions", "rewards", "successes", "step_times"):
        a, b = getattr(ep, name), getattr(back, name)
        assert a.shape == b.shape and np.array_equal(a, b), name
    assert (back.episode_id, back.source, back.participant) == (ep.episode_id, ep.source, ep.participant)


@SETTINGS
@given(ep=episodes(), which=st.sampled_from(["n_steps", "obs_dim", "source", "observations", "actions", "rewards",
                                             "nan", "successes"]), k=st.integers(1, 5))
def test_an_inconsistent_episode_message_names_its_field(ep, which, k):
    msg = episode_to_msg(ep, EpisodeMsg)
    if which == "n_steps":
        msg.n_steps = int(msg.n_steps) + k
    elif which == "obs_dim":
        msg.obs_dim = OBS_DIM + k
    elif which == "source":
        msg.source = 2 + k
    elif which == "observations":
        msg.observations = msg.observations[:-k]
    elif which == "actions":
        a = np.asarray(msg.actions)
        a[0] = 1.0 + k
        msg.actions = a.astype(np.float32).tolist()
    elif which == "rewards":
        msg.rewards = list(msg.rewards) + [0.0] * k
    elif which == "nan":
        o = np.asarray(msg.observations)
        o[k % len(o)] = np.nan
        msg.observations = o.astype(np.float32).tolist()
    else:
        msg.successes = list(msg.successes) + [True] * k
    try:
        msg_to_episode(msg)
    except MessageError as exc:
        assert "field" in str(exc) or "dims" in str(exc), str(exc)
    else:
        raise AssertionError(f"{which} went through")


@SETTINGS
@given(hidden=st.lists(st.integers(1, 16), min_size=1, max_size=3), seed=st.integers(0, 2**16),
       version=st.integers(0, 2**31), steps=st.integers(0, 2**62))
def test_a_policy_round_trip_is_the_identity(hidden, seed, version, steps):
    rng = np.random.default_rng(seed)
    o, g, a = OBS_DIM, GOAL_DIM, ACTION_DIM
    sizes = [o + g, *hidden, a]
    n = sum(sizes[i] * sizes[i + 1] + sizes[i + 1] for i in range(len(sizes) - 1))
    st_ = ActorState(version=version, env_steps=steps, params=rng.normal(size=n).astype(np.float32), hidden=tuple(hidden),
                     obs_dim=o, goal_dim=g, action_dim=a, max_action=1.0, obs_mean=rng.normal(size=o).astype(np.float32),
                     obs_std=rng.random(o).astype(np.float32), goal_mean=rng.normal(size=g).astype(np.float32),
                     goal_std=rng.random(g).astype(np.float32), clip=5.0)
    back = msg_to_actor_state(actor_state_to_msg(st_, PolicyWeights))
    assert back.hidden == st_.hidden and (back.version, back.env_steps) == (version, steps)
    for name in ("params", "obs_mean", "obs_std", "goal_mean", "goal_std"):
        assert np.array_equal(getattr(back, name), getattr(st_, name)), name
    msg = actor_state_to_msg(st_, PolicyWeights)
    msg.parameters = msg.parameters[:-1]
    try:
        msg_to_actor_state(msg)
        raise AssertionError("a short parameter vector went through")
    except MessageError as exc:
        assert "field 'parameters'" in str(exc)


@SETTINGS
@given(g=st.sampled_from(list(Granularity)), code=st.integers(0, 255), cls=st.integers(-128, 127),
       conf=st.floats(width=32, allow_subnormal=False), err=st.floats(width=32, allow_subnormal=False))
def test_feedback_fields_are_checked_or_taken(g, code, cls, conf, err):
    msg = NeuralFeedback()
    msg.granularity, msg.predicted_class, msg.confidence, msg.error_estimate = code, cls, conf, err
    try:
        d = msg_to_decoded(msg, g)
    except MessageError as exc:
        assert "field '" in str(exc)
        return
    assert 0.0 <= d.confidence <= 1.0
    assert (0 <= d.predicted_class < g.n_classes) if g.n_classes else 0.0 <= d.error_estimate <= 1.0
