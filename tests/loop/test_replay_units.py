"""The fNIRS replay's pure parts without a ROS graph: the alignment rule, the simulated participant,
live-window matching, and a window's message."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from neuroloop_nodes.data.alignment import episode_condition, episode_id, episode_participant, nearest_windows
from neuroloop_nodes.data.demonstrations import load_demonstrations
from neuroloop_nodes.data.labels import episode_labels
from neuroloop_nodes.data.loader import load_dataset
from neuroloop_nodes.decoders.evaluation import dataset_windows
from neuroloop_nodes.sim.expert import action_deviations
from neuroloop_nodes.sources.live import LiveMatcher, StreamClock
from neuroloop_nodes.sources.participant import SimulatedParticipant


def test_nearest_windows():
    ends = np.array([0.9, 1.5, 2.0])
    steps = np.array([0.0, 1.0, 1.6, 1.75, 2.4, 2.6, 5.0])
    np.testing.assert_array_equal(nearest_windows(steps, ends, 0.5), [-1, 0, 1, 1, 2, -1, -1])
    # a tie goes to the earlier window; the lag bound is inclusive
    np.testing.assert_array_equal(nearest_windows(np.array([1.2, 2.5]), ends, 0.5), [0, 2])
    np.testing.assert_array_equal(nearest_windows(np.array([0.1, 1.0]), np.array([]), 10.0), [-1, -1])
    np.testing.assert_array_equal(nearest_windows(np.array([0.1]), ends, 1.0), [0])  # before the first window


def test_episode_ids_round_trip():
    for pid, cond, i in [("001", "RW", 0), ("015", "RP", 37), ("123", "RW", 9999)]:
        eid = episode_id(pid, cond, i)
        assert episode_condition(eid) == cond and episode_participant(eid) == pid and eid % 10000 == i
    with pytest.raises(ValueError, match="condition must be one of"):
        episode_id("001", "FW", 0)


def test_one_alignment_rule_for_replay_and_crossfit():
    """The replay side and the cross-fitting import the rule and the id decoding from one module."""
    import inspect

    from neuroloop_nodes.decoders import crossfit
    from neuroloop_nodes.sources import recorded

    for mod in (crossfit, recorded):
        src = inspect.getsource(mod)
        assert "from neuroloop_nodes.data.alignment import" in src and "searchsorted" not in src
        assert "// 10000" not in src


@pytest.fixture(scope="module")
def participant(small_dataset):
    """Participant 001's labelled windows and the passive demonstrations."""
    root, meta = small_dataset
    ws = dataset_windows(load_dataset(root, "passive"))
    demos = load_demonstrations(root, "passive")
    return ws.subset(ws.participant == "001"), demos


def test_simulated_participant_reacts_with_a_recorded_window_of_the_actions_label(participant):
    pool, demos = participant
    failed = next(e for e in demos if not e.successes[-1])
    ep = dataclasses.replace(failed, source="online", episode_id=42)
    sp = SimulatedParticipant([pool], demos, "ternary", "001", stride_steps=5, seed=0, synthetic=True)
    out = sp.react(ep, 1000)
    steps = sorted(set(range(0, ep.n_steps, 5)) | {ep.n_steps - 1})
    assert [w.step_index for w in out] == steps
    assert [w.index for w in out] == list(range(1000, 1000 + len(steps)))
    truth = episode_labels(action_deviations(ep.actions, ep.obs[:-1], ep.desired_goal), False, sp.threshold)
    for w in out:
        assert w.kind == "participant" and w.episode_id == 42 and w.participant == "001" and w.synthetic
        assert w.labels_known and w.labels["ternary"] == truth["ternary"][w.step_index] and w.labels["binary"] == 1
        # the recorded window it sends was recorded with that same label
        i = int(np.flatnonzero(np.all(pool.features == w.features, axis=1))[0])
        assert pool.labels["ternary"][i] == w.labels["ternary"]


def test_simulated_participant_falls_back_to_the_nearest_label(participant):
    pool, demos = participant
    only_ok = pool.subset(pool.labels["ternary"] == 0)  # this participant "never produced" labels 1 and 2
    failed = next(e for e in demos if not e.successes[-1])
    sp = SimulatedParticipant([only_ok], demos, "ternary", "001", stride_steps=10)
    out = sp.react(dataclasses.replace(failed, source="online"), 0)
    assert out and all(w.labels["ternary"] in (1, 2) for w in out)  # truth kept


def test_stream_clock_anchors_on_the_earliest_arrival_and_restarts():
    c = StreamClock(rate=10.0, max_gap_s=2.0)
    # samples stamped in recorded time, sent 10x faster; a burst arrives when its last sample is due
    c.observe(np.array([100.0, 100.2, 100.4]), arrival=1000.04 + 0.0)  # the last one on time, latency 0
    assert c.to_loop(100.4) == pytest.approx(1000.04)
    c.observe(np.array([100.6, 100.8]), arrival=1000.09)  # 0.01 s late: the anchor stays
    assert c.to_loop(100.8) == pytest.approx(1000.08)
    c.observe(np.array([50.0, 50.2]), arrival=2000.0)  # a restarted stream clock: a new anchor
    assert c.restarts == 1 and c.to_loop(50.2) == pytest.approx(2000.0)


def test_live_window_takes_the_online_step_nearest_its_end_minus_the_delay():
    m = LiveMatcher(delay_s=5.0, max_lag_s=0.5, wait_s=2.0)
    w1, w2, w3 = (SimpleNamespace(episode_id=-1, step_index=-1) for _ in range(3))
    m.add_window(w1, loop_end=105.02, now=105.5)  # reacts to t = 100.02
    m.add_window(w2, loop_end=130.0, now=130.5)  # t = 125: the robot was idle then
    assert m.ready(now=105.6) == []  # no step at or after 100.02 seen yet: waits
    m.add_episode(7, 99.9 + 0.04 * np.arange(50))  # steps at 99.90 .. 101.86
    assert m.ready(now=105.7) == [w1] and (w1.episode_id, w1.step_index) == (7, 3)
    m.add_window(w3, loop_end=105.98, now=106.2)  # t = 100.98: step 27
    assert m.ready(now=106.3) == [w3] and (w3.episode_id, w3.step_index) == (7, 27)
    assert m.ready(now=131.0) == []  # w2 still waits for a later step, until wait_s
    assert m.ready(now=132.6) == [w2] and w2.episode_id == -1
    assert (m.matched, m.unmatched) == (2, 1)


class _Timer:
    """rclpy's Timer as far as the sim's idle wait uses it."""

    def __init__(self):
        self.canceled, self.resets = False, 0

    def cancel(self):
        self.canceled = True

    def is_canceled(self):
        return self.canceled

    def reset(self):
        self.canceled, self.resets = False, self.resets + 1


def _fake_sim(**fields):
    from neuroloop_nodes.nodes.sim_node import SimNode

    sim = SimpleNamespace(timer=_Timer(), **fields)
    sim._wake = lambda: SimNode._wake(sim)
    sim.inflight = lambda: SimNode.inflight(sim)
    return sim


def test_an_idle_sim_sleeps_until_a_status_or_weights_arrive():
    """Idle (flow control), the sim cancels its episode timer instead of polling; the learner's next
    status restarts it, and a status while it runs leaves the timer alone."""
    from neuroloop_nodes.nodes.sim_node import SimNode

    cfg = SimpleNamespace(wait_for_weights=False, max_episodes=0, max_inflight_episodes=3, n_sims=1)
    sim = _fake_sim(n_published=3, learner_base=0, learner_episodes=0, config=cfg, policy=None)
    SimNode.episode_callback(sim)  # 3 in flight of at most 3: idle
    assert sim.timer.is_canceled() and sim.n_published == 3
    SimNode.status_callback(sim, SimpleNamespace(episodes=2))
    assert not sim.timer.is_canceled() and sim.timer.resets == 1 and SimNode.inflight(sim) == 1
    SimNode.status_callback(sim, SimpleNamespace(episodes=3))  # running: no second reset
    assert sim.timer.resets == 1


def test_sim_flow_control_counts_from_its_own_start():
    """A restarted sim starts at episode 0 while the learner's count includes the earlier sim's episodes."""
    from neuroloop_nodes.nodes.sim_node import SimNode

    sim = _fake_sim(n_published=7, learner_base=None, learner_episodes=0, config=SimpleNamespace(n_sims=1))
    assert SimNode.inflight(sim) == 7  # no status yet: all of them
    SimNode.status_callback(sim, SimpleNamespace(episodes=1200))  # a learner that already learned 1200
    assert sim.learner_base == 1200 and SimNode.inflight(sim) == 7  # before the fix: 7 - 1200 < 0, never throttled
    SimNode.status_callback(sim, SimpleNamespace(episodes=1205))
    assert SimNode.inflight(sim) == 2
    SimNode.status_callback(sim, SimpleNamespace(episodes=1100))  # the learner resumed from an older checkpoint
    assert SimNode.inflight(sim) == 7
    # one of two sims: half of what the learner took since this sim started is its share
    two = _fake_sim(n_published=7, learner_base=None, learner_episodes=0, config=SimpleNamespace(n_sims=2))
    SimNode.status_callback(two, SimpleNamespace(episodes=100))
    SimNode.status_callback(two, SimpleNamespace(episodes=110))
    assert SimNode.inflight(two) == 2
