"""The feedback matching rule on hand-made window / episode sequences, with a fake clock."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import pytest

from neuroloop_nodes.agent.config import FeedbackConfig
from neuroloop_nodes.loop.matcher import FeedbackMatcher, window_of_step
from neuroloop_nodes.types import DecodeResult, Episode


def ep(eid: int, T: int = 6, source: str = "demonstration") -> Episode:
    return Episode(obs=np.zeros((T + 1, 25), np.float32), achieved_goal=np.zeros((T + 1, 3), np.float32),
                   desired_goal=np.zeros(3, np.float32), actions=np.zeros((T, 4), np.float32),
                   rewards=-np.ones(T, np.float32), successes=np.zeros(T, bool), episode_id=eid, source=source)


def fb(c: int, p: float = 0.8, e: float = float("nan")) -> DecodeResult:
    return DecodeResult(c, p, e)


def test_a_demonstration_waits_for_every_named_window():
    applied = []
    m = FeedbackMatcher("ternary", feedback_timeout_s=5.0, on_applied=lambda *a: applied.append(a[:4]))
    for w in (10, 11, 12):
        m.add_window(w, now=0.0)
    m.add_demonstration(ep(1), [10, 10, 11, -1, 12, 12], now=0.5, sequence_length=1)
    m.add_feedback(10, fb(0))
    m.add_feedback(11, fb(2, 0.6))
    assert m.poll_demonstrations(1.0) == 0 and not m.demonstrations_complete  # window 12 not decoded yet
    m.add_feedback(12, fb(1, 0.4))
    assert m.poll_demonstrations(1.1) == 1 and m.demonstrations_complete
    ((e, f),) = m.take_demonstrations()
    assert e.episode_id == 1
    np.testing.assert_array_equal(f.predicted_class, [0, 0, 2, -1, 1, 1])
    np.testing.assert_allclose(f.confidence, [0.8, 0.8, 0.6, 0.0, 0.4, 0.4])
    assert m.feedback_applied == 5 and m.feedback_missing == 0
    assert applied == [("demonstration", 1, t, w) for t, w in ((0, 10), (1, 10), (2, 11), (4, 12), (5, 12))]


def test_a_demonstration_times_out_after_its_last_window_was_seen():
    m = FeedbackMatcher("binary", feedback_timeout_s=5.0)
    m.add_window(20, now=0.0)
    m.add_demonstration(ep(2, T=4), [20, 20, 21, 21], now=1.0)
    m.add_feedback(20, fb(1))
    assert m.poll_demonstrations(5.9) == 0  # 4.9 s after its arrival
    m.add_window(21, now=4.0)  # the last window seen later: the wait runs from there
    assert m.poll_demonstrations(8.9) == 0
    assert m.poll_demonstrations(9.1) == 1
    (_, f), = m.take_demonstrations()
    np.testing.assert_array_equal(f.predicted_class, [1, 1, -1, -1])  # window 21 never decoded: no feedback
    assert m.feedback_missing == 1 and m.feedback_applied == 2


def test_demonstrations_ready_when_the_stream_is_complete_or_waited_out():
    m = FeedbackMatcher("ternary", feedback_timeout_s=1.0)
    m.add_demonstration(ep(3, T=2), [-1, -1], now=0.0, sequence_length=2)
    m.poll_demonstrations(0.0)  # names no window: ready at once
    assert not m.demonstrations_ready(waited_out=False)  # one of two announced
    warned = []
    assert m.demonstrations_ready(waited_out=True, warn=warned.append) and warned
    m.add_demonstration(ep(4, T=2), [30, 30], now=0.0)
    assert not m.demonstrations_ready(waited_out=True)  # one still waits for its feedback
    m.poll_demonstrations(2.0)
    assert m.demonstrations_ready(waited_out=False)
    assert [e.episode_id for e, _ in m.take_demonstrations()] == [3, 4]


def test_an_online_step_takes_the_latest_window_at_or_before_it():
    m = FeedbackMatcher("ternary", rules=FeedbackConfig(mode="decoded", credit="forward_fill"))
    m.add_online(ep(7, T=8, source="online"), now=0.0)
    m.add_window(100, now=0.2, online_episode=7, step=2)
    m.add_window(101, now=0.3, online_episode=7, step=5)
    m.add_window(102, now=0.4, online_episode=7, step=7)
    m.add_window(200, now=0.4, online_episode=8, step=0)  # another episode's
    m.add_feedback(100, fb(2))
    m.add_feedback(101, fb(0))
    assert m.ready_online(0.9) == []  # still waiting
    ((e, f),) = m.ready_online(1.0)
    assert e.episode_id == 7
    np.testing.assert_array_equal(f.predicted_class, [-1, -1, 2, 2, 2, 0, 0, -1])  # 102 not decoded in time
    assert m.feedback_missing == 1 and m.feedback_applied == 5
    assert 8 in m.online_windows and 7 not in m.online_windows


def test_online_episodes_leave_in_arrival_order_and_without_feedback_when_off():
    m = FeedbackMatcher("ternary")
    m.add_online(ep(1, source="online"), now=0.0)
    m.add_online(ep(2, source="online"), now=0.5)
    assert [e.episode_id for e, _ in m.ready_online(1.2)] == [1]
    assert [e.episode_id for e, _ in m.ready_online(1.5)] == [2]
    off = FeedbackMatcher("ternary", rules=FeedbackConfig(mode="off"))
    off.add_online(ep(3, source="online"), now=0.0)
    ((e, f),) = off.ready_online(0.0)
    assert e.episode_id == 3 and f is None


def test_continuous_feedback_carries_the_error_estimate():
    m = FeedbackMatcher("continuous")
    m.add_demonstration(ep(5, T=3), [1, 2, -1], now=0.0)
    m.add_feedback(1, fb(-1, 0.9, 0.25))
    m.add_feedback(2, fb(-1, 0.7, 0.75))
    m.poll_demonstrations(0.0)
    (_, f), = m.take_demonstrations()
    np.testing.assert_array_equal(f.predicted_class, [-1, -1, -1])
    np.testing.assert_allclose(f.error_estimate, [0.25, 0.75, np.nan])
    assert m.feedback_applied == 2


def test_decoded_with_truth_pairs_windows_with_their_feedback():
    m = FeedbackMatcher("ternary")
    m.add_window(1, now=0.0, truth=(0, 2.0))
    m.add_window(2, now=0.0, truth=(1, 0.0))
    m.add_feedback(1, fb(2, 0.5))
    ((src, y, (c, p, e)),) = m.decoded_with_truth()
    assert (src, y, c, p) == (0, 2.0, 2, 0.5) and np.isnan(e)


def test_response_credit_covers_the_steps_around_the_named_one_and_no_others():
    # windows name steps 0, 10, 20 and 49 of a 50-step episode; each response covers +-3 steps
    per = window_of_step(50, [(10, 101), (0, 100), (20, 102), (49, 103)], "response", spread_steps=3)
    want = np.full(50, -1)
    want[0:4], want[7:14], want[17:24], want[46:50] = 100, 101, 102, 103
    np.testing.assert_array_equal(per, want)
    # overlapping responses: a step takes the nearest window, the later one on a tie
    per = window_of_step(10, [(2, 1), (6, 2)], "response", spread_steps=4)
    np.testing.assert_array_equal(per, [1, 1, 1, 1, 2, 2, 2, 2, 2, 2])
    # forward fill is the rule it was
    np.testing.assert_array_equal(window_of_step(6, [(2, 7), (4, 8)], "forward_fill"), [-1, -1, 7, 7, 8, 8])
    # steps outside the episode are ignored, spread 0 credits the named step only
    np.testing.assert_array_equal(window_of_step(4, [(9, 5), (1, 6)], "response", 0), [-1, 6, -1, -1])
    with pytest.raises(ValueError, match="feedback.credit"):
        window_of_step(4, [], "nearest")


def test_an_online_episode_under_response_credit():
    m = FeedbackMatcher("binary", rules=FeedbackConfig(mode="decoded", credit="response", spread_steps=1))
    m.add_online(ep(3, T=8, source="online"), now=0.0)
    m.add_window(10, now=0.1, online_episode=3, step=1)
    m.add_window(11, now=0.1, online_episode=3, step=6)
    m.add_feedback(10, fb(0, 0.9))
    m.add_feedback(11, fb(1, 0.6))
    ((e, f),) = m.ready_online(1.0)
    np.testing.assert_array_equal(f.predicted_class, [0, 0, 0, -1, -1, 1, 1, 1])
    np.testing.assert_allclose(f.confidence, [0.9, 0.9, 0.9, 0, 0, 0.6, 0.6, 0.6])
    assert m.feedback_applied == 6


def test_feedback_waiting_in_a_checkpoint_comes_back_from_old_and_new_checkpoints(tmp_path):
    """The matcher's feedback is a types.DecodeResult; a checkpoint of the earlier format (its own
    three-field Decoded, tests/loop/data/pending_feedback_v1.pt) still loads, as DecodeResult."""
    import torch

    from neuroloop_nodes.agent.learner import Learner

    old = Learner.read_checkpoint(Path(__file__).parent / "data" / "pending_feedback_v1.pt")
    fb_old = old["extra"]["demonstrations"]["feedback"]
    assert all(type(d) is DecodeResult for d in fb_old.values())
    assert fb_old[10].predicted_class == 2 and fb_old[10].confidence == pytest.approx(0.9)
    assert np.isnan(fb_old[10].error_estimate) and fb_old[11] == DecodeResult(-1, 0.7, 0.25)
    assert fb_old[11].probabilities.shape == (0,)
    m = FeedbackMatcher("ternary")
    m.add_feedback(3, DecodeResult(1, 0.6, float("nan"), np.array([0.2, 0.6, 0.2], np.float32)))
    m.pending_demos[7] = (ep(7), np.array([3, 3]), 0.0)
    path = tmp_path / "ckpt.pt"
    torch.save({"extra": {"demonstrations": m.demo_state()}}, path)
    back = FeedbackMatcher("ternary")
    assert back.restore_demo_state(Learner.read_checkpoint(path)["extra"]["demonstrations"], 0.0) == 1
    assert back.feedback[3] == DecodeResult(1, 0.6, float("nan")) or back.feedback[3].predicted_class == 1
    np.testing.assert_allclose(back.feedback[3].probabilities, [0.2, 0.6, 0.2])
