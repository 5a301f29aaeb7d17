"""The fNIRS replay's pure parts without a ROS graph: nearest_windows and the simulated participant."""

from __future__ import annotations

import dataclasses
import heapq
import time
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("rclpy")

from neuroloop_msgs.msg import Episode as EpisodeMsg, FnirsWindow  # noqa: E402
from neuroloop_nodes.data.demonstrations import load_demonstrations  # noqa: E402
from neuroloop_nodes.data.labels import episode_labels  # noqa: E402
from neuroloop_nodes.data.loader import load_dataset  # noqa: E402
from neuroloop_nodes.decoders.evaluation import dataset_windows  # noqa: E402
from neuroloop_nodes.nodes.convert import episode_to_msg  # noqa: E402
from neuroloop_nodes.nodes.fnirs_replay_node import FnirsReplayNode, nearest_windows  # noqa: E402
from neuroloop_nodes.sim.expert import action_deviations  # noqa: E402


def test_nearest_windows():
    ends = np.array([0.9, 1.5, 2.0])
    steps = np.array([0.0, 1.0, 1.6, 1.75, 2.4, 2.6, 5.0])
    np.testing.assert_array_equal(nearest_windows(steps, ends, 0.5), [-1, 0, 1, 1, 2, -1, -1])
    # a tie goes to the earlier window; the lag bound is inclusive
    np.testing.assert_array_equal(nearest_windows(np.array([1.2, 2.5]), ends, 0.5), [0, 2])
    np.testing.assert_array_equal(nearest_windows(np.array([0.1, 1.0]), np.array([]), 10.0), [-1, -1])
    np.testing.assert_array_equal(nearest_windows(np.array([0.1]), ends, 1.0), [0])  # before the first window


@pytest.fixture(scope="module")
def participant(small_dataset):
    """A simulated participant (the node's state without a node) drawing from participant 001's windows."""
    root, meta = small_dataset
    ws = dataset_windows(load_dataset(root, "passive"))
    pool = ws.subset(ws.participant == "001")
    demos = load_demonstrations(root, "passive")
    return pool, meta["ternary_thresholds"]["RW"], demos


def _fake(pool, thr):
    fake = SimpleNamespace(
        config=SimpleNamespace(granularity="ternary", participant_stride_steps=5, haemodynamic_delay_s=4.0,
                               rate_factor=100.0),
        pool=pool, pool_pid="001", rng=np.random.default_rng(0), threshold=thr, dev_range=(0.0, 5.0),
        next_window_index=1000, participant_counter=0, pending=[], synthetic=True,
        get_logger=lambda: SimpleNamespace(warning=lambda text: None))
    fake._window_msg = lambda *a: FnirsReplayNode._window_msg(fake, *a)
    return fake


def test_simulated_participant_reacts_with_a_recorded_window_of_the_actions_label(participant):
    pool, thr, demos = participant
    failed = next(e for e in demos if not e.successes[-1])
    ep = dataclasses.replace(failed, source="online", episode_id=42)
    fake = _fake(pool, thr)
    t0 = time.monotonic()
    FnirsReplayNode.online_episode_callback(fake, episode_to_msg(ep, EpisodeMsg))
    out = [heapq.heappop(fake.pending) for _ in range(len(fake.pending))]
    steps = sorted(set(range(0, ep.n_steps, 5)) | {ep.n_steps - 1})
    assert [w.step_index for _, _, w in out] == steps
    assert [w.window_index for _, _, w in out] == list(range(1000, 1000 + len(steps)))
    truth = episode_labels(action_deviations(ep.actions, ep.obs[:-1], ep.desired_goal), False, thr)
    for due, _, w in out:
        assert w.source == FnirsWindow.SOURCE_PARTICIPANT and w.episode_id == 42 and w.participant == "001"
        assert w.labels_known and w.ternary_label == truth["ternary"][w.step_index] and w.binary_label == 1
        # the recorded window it sends was recorded with that same label
        sent = np.asarray(w.features, np.float32)
        i = int(np.flatnonzero(np.all(pool.features.astype(np.float32) == sent, axis=1))[0])
        assert pool.labels["ternary"][i] == w.ternary_label
        assert t0 + 0.04 - 0.01 <= due <= time.monotonic() + 0.04  # haemodynamic delay / rate factor
    assert fake.next_window_index == 1000 + len(steps)


def test_simulated_participant_falls_back_to_the_nearest_label(participant):
    pool, thr, demos = participant
    only_ok = pool.subset(pool.labels["ternary"] == 0)  # this participant "never produced" labels 1 and 2
    failed = next(e for e in demos if not e.successes[-1])
    fake = _fake(only_ok, thr)
    FnirsReplayNode.online_episode_callback(fake, episode_to_msg(dataclasses.replace(failed, source="online"), EpisodeMsg))
    assert fake.pending and all(w.ternary_label in (1, 2) for _, _, w in fake.pending)  # truth kept


def test_sim_flow_control_counts_from_its_own_start():
    """A restarted sim starts at episode 0 while the learner's count includes the earlier sim's episodes."""
    from neuroloop_nodes.nodes.sim_node import SimNode

    sim = SimpleNamespace(episode_id=7, learner_base=None, learner_episodes=0)
    assert SimNode.inflight(sim) == 7  # no status yet: all of them
    SimNode.status_callback(sim, SimpleNamespace(episodes=1200))  # a learner that already learned 1200
    assert sim.learner_base == 1200 and SimNode.inflight(sim) == 7  # before the fix: 7 - 1200 < 0, never throttled
    SimNode.status_callback(sim, SimpleNamespace(episodes=1205))
    assert SimNode.inflight(sim) == 2
    SimNode.status_callback(sim, SimpleNamespace(episodes=1100))  # the learner resumed from an older checkpoint
    assert SimNode.inflight(sim) == 7
