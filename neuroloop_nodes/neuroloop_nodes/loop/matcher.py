"""Which decoded window's feedback belongs to which transition: the matching rule, written once.

A plain object the learner node feeds from its subscriptions and drives from
a timer (tests drive it with a fake clock): windows, decoded feedback,
demonstrations and online episodes go in with the time they arrived;
episodes come out with a per-step :class:`~neuroloop_nodes.types.Feedback`
once the rule says they are ready.

The rule (docs/design.md, "Feedback matching"):

- a demonstration names, per step, the window whose feedback belongs to it
  (``window_indices``, -1 = none; the replay aligned them). It waits until
  every named window has been decoded, or until ``feedback_timeout_s``
  after the last of its windows was seen (or after its own arrival, if
  that was later); steps whose window got no feedback carry none (class -1,
  no error estimate) and each such window counts in ``feedback_missing``;
- an online episode waits ``feedback.wait_s`` for the simulated participant's
  windows (each names an episode and a step, the action the response reacts
  to); with ``feedback.credit`` "forward_fill" a step takes the feedback of
  the latest window at or before it, none before the first; with "response"
  (the default, defaults.py CREDIT_RULE) each window credits the steps its haemodynamic response covers,
  within ``feedback.spread_steps`` of the step it names on either side, a
  step covered by several taking the nearest (the later on a tie) and a step
  no response covers taking none; that episode's
  windows without feedback at the end of the wait count in
  ``feedback_missing``. With ``feedback.mode`` off, online episodes pass
  at once without feedback.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from neuroloop_nodes.agent.signal_config import FEEDBACK_MODES, ONLINE_CREDIT, FeedbackConfig
from neuroloop_nodes.defaults import CREDIT_RULE, FEEDBACK_TIMEOUT_S, RESPONSE_SPREAD_STEPS
from neuroloop_nodes.types import DecodeResult, Episode, Feedback, Granularity

__all__ = ["FeedbackMatcher", "ONLINE_CREDIT", "window_of_step"]

# A matcher made without the run's feedback section matches online feedback (as with a participant watching).
WATCHED = FeedbackConfig(mode=FEEDBACK_MODES[1])


def window_of_step(n_steps: int, windows: list[tuple[int, int]], credit: str = CREDIT_RULE,
                   spread_steps: int = RESPONSE_SPREAD_STEPS) -> np.ndarray:
    """(T,) the window whose feedback each step of an online episode takes (-1 = none), from the
    episode's (named step, window index) pairs, under the credit rule (module docstring)."""
    per_step = np.full(n_steps, -1, np.int64)
    ws = sorted((int(s), int(w)) for s, w in windows if 0 <= s < n_steps)
    if credit == "forward_fill":
        for step, w in ws:
            per_step[step:] = w
        return per_step
    if credit != "response":
        raise ValueError(f"feedback.credit must be one of {list(ONLINE_CREDIT)}, got {credit!r}")
    best = np.full(n_steps, np.inf)
    steps = np.arange(n_steps)
    for step, w in ws:  # in step order, so on a tie (<=) the later window wins
        d = np.abs(steps - step).astype(float)
        take = (d <= spread_steps) & (d <= best)
        per_step[take], best[take] = w, d[take]
    return per_step


class FeedbackMatcher:
    """``rules``: the run's ``feedback`` section: off, online episodes pass at once without feedback;
    else each waits ``rules.wait_s`` (``online_wait_s`` instead where the caller's clock is not wall
    time) and its windows credit its steps by ``rules.credit``. ``on_applied(source, episode_id, step,
    window, decoded)`` is called for every step that got feedback."""

    def __init__(self, granularity: Granularity | str, feedback_timeout_s: float = FEEDBACK_TIMEOUT_S,
                 rules: FeedbackConfig = WATCHED,
                 on_applied: Callable[[str, int, int, int, DecodeResult], None] | None = None,
                 online_wait_s: float | None = None) -> None:
        self.rules = rules
        self.granularity = Granularity(granularity)
        self.feedback_timeout_s = feedback_timeout_s
        self.online_wait_s = rules.wait_s if online_wait_s is None else online_wait_s
        self.on_applied = on_applied
        self.feedback: dict[int, DecodeResult] = {}  # window index -> its decoded feedback
        self.window_seen: dict[int, float] = {}  # recorded windows: index -> when seen
        self.online_windows: dict[int, list[tuple[int, int]]] = {}  # online episode id -> [(step, window)]
        self.truth: dict[int, tuple[int, float]] = {}  # window index -> (source, true label), for the report
        self.pending_demos: dict[int, tuple[Episode, np.ndarray, float]] = {}  # id -> (episode, windows, arrival)
        self.ready_demos: list[tuple[Episode, Feedback]] = []
        self.expected_demos: int | None = None  # length of the demonstration stream, once known
        self.held_online: list[tuple[float, Episode]] = []  # (arrival, episode)
        self.feedback_applied = 0
        self.feedback_missing = 0

    # -- inputs -------------------------------------------------------------------------------------
    def add_feedback(self, window_index: int, decoded: DecodeResult) -> None:
        self.feedback[int(window_index)] = decoded

    def add_window(self, window_index: int, now: float, online_episode: int | None = None, step: int = 0,
                   truth: tuple[int, float] | None = None) -> None:
        """A window was seen: a recorded one, or (``online_episode``) one the simulated participant
        sent for ``step`` of that online episode. ``truth``: (source, true label) when known."""
        w = int(window_index)
        if truth is not None:
            self.truth[w] = truth
        if online_episode is None:
            self.window_seen[w] = now
        else:
            self.online_windows.setdefault(int(online_episode), []).append((int(step), w))

    def add_demonstration(self, episode: Episode, window_indices, now: float, sequence_length: int = 0) -> bool:
        """Hold a demonstration until its feedback is in; False (ignored) if it is already held or
        finished (re-delivered by the transient-local history after a restart)."""
        idx = np.asarray(window_indices, dtype=np.int64)
        if idx.size != episode.n_steps:
            raise ValueError(f"{idx.size} window indices for {episode.n_steps} steps")
        if sequence_length:
            self.expected_demos = int(sequence_length)
        eid = int(episode.episode_id)
        if eid in self.pending_demos or any(int(e.episode_id) == eid for e, _ in self.ready_demos):
            return False
        self.pending_demos[eid] = (episode, idx, now)
        return True

    # -- what survives a restart ------------------------------------------------------------------
    def demo_state(self) -> dict:
        """The demonstrations received but not yet taken, with the feedback they wait for (for a checkpoint).

        Finished ones keep their per-step feedback; waiting ones keep their
        window indices, the feedback already decoded for those windows and
        when those windows were seen.
        """
        need = {int(w) for _, idx, _ in self.pending_demos.values() for w in idx if w >= 0}
        return {
            "ready": list(self.ready_demos),
            "pending": [(ep, idx) for ep, idx, _ in self.pending_demos.values()],
            "feedback": {w: self.feedback[w] for w in need if w in self.feedback},
            "window_seen": sorted(w for w in need if w in self.window_seen),
            "expected": self.expected_demos,
        }

    def restore_demo_state(self, state: dict, now: float) -> int:
        """Take back what :meth:`demo_state` saved; waiting ones wait afresh from ``now``. Returns how many."""
        for w, d in (state.get("feedback") or {}).items():
            self.feedback.setdefault(int(w), d)
        for w in state.get("window_seen") or []:
            self.window_seen.setdefault(int(w), now)
        ready_ids = {int(e.episode_id) for e, _ in self.ready_demos}
        for e, f in state.get("ready") or []:
            if int(e.episode_id) not in ready_ids:
                self.ready_demos.append((e, f))
                ready_ids.add(int(e.episode_id))
        for e, idx in state.get("pending") or []:
            if int(e.episode_id) not in ready_ids:
                self.pending_demos.setdefault(int(e.episode_id), (e, np.asarray(idx, np.int64), now))
        if state.get("expected") is not None:
            self.expected_demos = int(state["expected"])
        return len(self.ready_demos) + len(self.pending_demos)

    def add_online(self, episode: Episode, now: float) -> None:
        self.held_online.append((now, episode))

    # -- outputs ------------------------------------------------------------------------------------
    @property
    def counts(self) -> dict[str, int]:
        return {"feedback_applied": self.feedback_applied, "feedback_missing": self.feedback_missing}

    def restore_counts(self, counts: dict) -> None:
        self.feedback_applied = int(counts.get("feedback_applied", 0))
        self.feedback_missing = int(counts.get("feedback_missing", 0))

    def _demo_ready(self, idx: np.ndarray, arrival: float, now: float) -> bool:
        need = {int(w) for w in idx if w >= 0}
        if all(w in self.feedback for w in need):
            return True
        last = max([arrival] + [self.window_seen.get(w, arrival) for w in need])
        return now - last > self.feedback_timeout_s

    def poll_demonstrations(self, now: float) -> int:
        """Finish the demonstrations whose wait is over; returns how many finished."""
        done = [eid for eid, (_, idx, t) in self.pending_demos.items() if self._demo_ready(idx, t, now)]
        for eid in done:
            ep, idx, _ = self.pending_demos.pop(eid)
            self.feedback_missing += sum(1 for w in {int(w) for w in idx if w >= 0} if w not in self.feedback)
            self.ready_demos.append((ep, self._per_step("demonstration", ep, idx)))
        return len(done)

    @property
    def demonstrations_complete(self) -> bool:
        """The whole announced stream arrived and every demonstration finished waiting."""
        return (self.expected_demos is not None and not self.pending_demos
                and len(self.ready_demos) >= self.expected_demos)

    def demonstrations_ready(self, waited_out: bool, warn: Callable[[str], None] | None = None) -> bool:
        """Ready to inject: the stream is complete, or (``waited_out``: the driver waited long
        enough) every demonstration that did arrive finished waiting (``warn`` says so)."""
        if self.demonstrations_complete:
            return True
        if waited_out and not self.pending_demos:
            if warn is not None:
                warn(f"no complete demonstration stream; injecting the {len(self.ready_demos)} received")
            return True
        return False

    def take_demonstrations(self) -> list[tuple[Episode, Feedback]]:
        """The finished demonstrations, in episode-id order (and forget them)."""
        out = sorted(self.ready_demos, key=lambda p: p[0].episode_id)
        self.ready_demos = []
        return out

    def ready_online(self, now: float, limit: int | None = None) -> list[tuple[Episode, Feedback | None]]:
        """Online episodes whose wait is over (at most ``limit``), in arrival order, with their feedback."""
        out = []
        while self.held_online and (not self.rules.on or now - self.held_online[0][0] >= self.online_wait_s) \
                and (limit is None or len(out) < limit):
            _, ep = self.held_online.pop(0)
            windows = sorted(self.online_windows.pop(ep.episode_id, []))
            if not self.rules.on:
                out.append((ep, None))
                continue
            per_step = window_of_step(ep.n_steps, windows, self.rules.credit, self.rules.spread_steps)
            self.feedback_missing += sum(1 for _, w in windows if w not in self.feedback)
            self._true_labels(ep, per_step)
            out.append((ep, self._per_step("online", ep, per_step)))
        return out

    def _true_labels(self, ep: Episode, window_of_step: np.ndarray) -> None:
        """Put the simulated participant's true label of each step's window in ``ep.labels`` (the
        ``oracle`` label control's online source); -1 / NaN where a step has no window or its truth
        is unknown. Nothing is set when none of the episode's windows carried a truth."""
        truths = [self.truth.get(int(w)) if w >= 0 else None for w in window_of_step]
        if all(t is None for t in truths):
            return
        if self.granularity is Granularity.CONTINUOUS:
            lab = np.array([np.nan if t is None else float(t[1]) for t in truths], np.float32)
        else:
            lab = np.array([-1 if t is None else int(t[1]) for t in truths], np.int64)
        ep.labels[self.granularity.value] = lab

    def decoded_with_truth(self) -> list[tuple[int, float, tuple[int, float, float]]]:
        """(window source, true label, (class, confidence, error)) for each decoded window whose truth is known."""
        return [(src, y, (d.predicted_class, d.confidence, d.error_estimate))
                for w, (src, y) in self.truth.items() if (d := self.feedback.get(w)) is not None]

    def _per_step(self, source: str, ep: Episode, window_of_step: np.ndarray) -> Feedback:
        T = ep.n_steps
        cls = np.full(T, -1, np.int64)
        conf = np.zeros(T, np.float32)
        err = np.full(T, np.nan, np.float32)
        for t, w in enumerate(window_of_step):
            d = self.feedback.get(int(w)) if w >= 0 else None
            if d is None:
                continue
            cls[t], conf[t], err[t] = d.predicted_class, d.confidence, d.error_estimate
            if self.on_applied is not None:
                self.on_applied(source, int(ep.episode_id), t, int(w), d)
        self.feedback_applied += int(((cls >= 0) | np.isfinite(err)).sum())
        if self.granularity is Granularity.CONTINUOUS:
            return Feedback(self.granularity, np.full(T, -1, np.int64), conf, err)
        return Feedback(self.granularity, cls, conf, None)
