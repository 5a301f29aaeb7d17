"""Live windows on the loop clock, and which online robot step each one reacts to.

A live window (sources/lsl.py) is not tied to a recorded episode, so it is matched to the
robot's online actions by time, with the rule the recorded data uses (``data.alignment.nearest``):

- ``StreamClock`` maps stream time to the loop clock (system time, as the nodes stamp):
  ``loop = t / rate + anchor``. Every sample arrives no earlier than it was sent, so
  ``arrival - t / rate`` bounds the anchor from above and its running minimum is the anchor
  plus the smallest delivery latency seen (the last sample of each burst is sent on time).
  ``rate`` is 1 for a real device; a player at 10x sends recorded-time stamps 10x faster.
  A jump of the stream clock by more than ``max_gap_s`` (a restarted device) starts afresh.
- ``LiveMatcher``: a window whose last sample is at loop time ``T`` shows the brain's response
  to the action taken ``delay`` earlier (the haemodynamic delay, recording seconds / rate). It
  takes the online step whose loop-clock time (the sim stamps each step in ``step_times``) is
  nearest to ``T - delay``, within ``max_lag``; the window then names that episode and step,
  exactly like a simulated participant's window, and the learner's matcher gives its feedback
  to that step and the rest of the episode (loop/matcher.py). A window waits until a step at
  or after ``T - delay`` has been seen, or ``wait_s``; then it goes out, unmatched if no step
  was near (the robot was idle then), and is counted.
"""

from __future__ import annotations

import numpy as np

from neuroloop_nodes.data.alignment import nearest


class StreamClock:
    def __init__(self, rate: float = 1.0, max_gap_s: float = 2.0):
        if rate <= 0:
            raise ValueError(f"rate must be > 0, got {rate}")
        self.rate, self.max_gap_s = float(rate), float(max_gap_s)
        self.anchor: float | None = None
        self.last_t: float | None = None
        self.restarts = 0

    def observe(self, times: np.ndarray, arrival: float) -> None:
        """Samples with stream times ``times`` (seconds) arrived at loop time ``arrival``."""
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        if t.size == 0:
            return
        prev = np.concatenate([[t[0] if self.last_t is None else self.last_t], t[:-1]])
        jumps = np.flatnonzero(np.abs(t - prev) > self.max_gap_s)
        if jumps.size:
            self.anchor, self.restarts = None, self.restarts + 1
            t = t[jumps[-1]:]
        cand = float(np.min(arrival - t / self.rate))
        self.anchor = cand if self.anchor is None else min(self.anchor, cand)
        self.last_t = float(t[-1])

    def to_loop(self, t: float) -> float:
        if self.anchor is None:
            raise RuntimeError("StreamClock.to_loop before any sample was observed")
        return float(t) / self.rate + self.anchor


class LiveMatcher:
    """Tag live windows with the online (episode, step) they react to; see the module docstring."""

    def __init__(self, delay_s: float, max_lag_s: float, wait_s: float = 2.0, history_s: float = 120.0):
        self.delay_s, self.max_lag_s, self.wait_s, self.history_s = delay_s, max_lag_s, wait_s, history_s
        self.step_time = np.zeros(0)  # loop-clock time of every recent online step, sorted
        self.step_episode = np.zeros(0, np.int64)
        self.step_index = np.zeros(0, np.int64)
        self.waiting: list = []  # (arrival, target time, window)
        self.matched = self.unmatched = 0

    def add_episode(self, episode_id: int, step_times: np.ndarray) -> None:
        """An online episode's steps, with their loop-clock times (seconds)."""
        t = np.asarray(step_times, dtype=np.float64)
        keep = self.step_time > (t.max() if t.size else 0.0) - self.history_s
        order = np.argsort(np.concatenate([self.step_time[keep], t]), kind="stable")
        self.step_time = np.concatenate([self.step_time[keep], t])[order]
        self.step_episode = np.concatenate([self.step_episode[keep], np.full(t.size, int(episode_id))])[order]
        self.step_index = np.concatenate([self.step_index[keep], np.arange(t.size)])[order]

    def add_window(self, window, loop_end: float, now: float) -> None:
        """``window`` (a WindowOut) ended at loop time ``loop_end``; it arrived at ``now``."""
        self.waiting.append((now, loop_end - self.delay_s, window))

    def ready(self, now: float) -> list:
        """Windows whose match is settled, tagged (episode_id, step_index) or left at -1."""
        out, keep = [], []
        latest = self.step_time[-1] if self.step_time.size else -np.inf
        for arrival, target, w in self.waiting:
            if latest < target and now - arrival < self.wait_s:
                keep.append((arrival, target, w))
                continue
            j = int(nearest(np.array([target]), self.step_time, self.max_lag_s)[0])
            if j >= 0:
                w.episode_id, w.step_index = int(self.step_episode[j]), int(self.step_index[j])
                self.matched += 1
            else:
                self.unmatched += 1
            out.append(w)
        self.waiting = keep
        return out
