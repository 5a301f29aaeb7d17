"""Recorded window sources: a dataset directory or a bag, as a time-ordered schedule, and its pacer.

``dataset_schedule`` cuts every replayed session into windows (stride ``window_stride`` on the
5.2 Hz grid) and places each demonstration just before its first step, naming per step the
window whose feedback belongs to it (``data.alignment.nearest_windows`` after moving the task
clock to the fNIRS clock by the session's offset). Sessions follow one another with a 1-s
pause. ``bag_schedule`` replays a bag's recorded windows and demonstrations as raw CDR at
their recorded spacing. ``Pacer`` says which events are due: at the recorded pace divided by
``rate_factor``, or (rate 0) as fast as the decoder keeps up.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from neuroloop_nodes.configbase import ConfigError
from neuroloop_nodes.data.alignment import episode_condition, nearest_windows
from neuroloop_nodes.data.demonstrations import load_demonstrations
from neuroloop_nodes.data.features import make_windows
from neuroloop_nodes.data.loader import DataFormatError, load_dataset
from neuroloop_nodes.defaults import MAX_LAG_S, PARTICIPANTS
from neuroloop_nodes.sources.base import from_window_set

TOPIC_KINDS = {"/fnirs/windows": "window_raw", "/demonstrations": "demo_raw"}


@dataclass
class Schedule:
    """Events (recording seconds from the start, order, kind, payload), sorted.

    kinds: "window" (a WindowOut), "demo" ((Episode, per-step window indices)), and from a
    bag "window_raw" / "demo_raw" (CDR bytes)."""

    events: list
    n_demos: int
    n_windows: int
    summary: str
    window_sets: list = field(default_factory=list)  # the replayed sessions' windows (a simulated participant's pool)
    demos: list = field(default_factory=list)
    synthetic: bool = False


def select_participants(wanted: str, available: list[str]) -> list[str]:
    """Parameter 'participants' ("all" or comma-separated ids) against what a dataset has."""
    if wanted in ("", "all"):
        return available
    ids = [p.strip().zfill(3) for p in wanted.split(",") if p.strip()]
    missing = sorted(set(ids) - set(available))
    if missing:
        raise ConfigError(f"parameter 'participants': {', '.join(missing)} not in the dataset "
                          f"(has {', '.join(available)})")
    return ids


def dataset_schedule(dataset_dir: str, task: str, participants: str = PARTICIPANTS, window_stride: int = 1,
                     max_lag_s: float = MAX_LAG_S, publish_demonstrations: bool = True,
                     log=lambda text: None) -> Schedule:
    if not dataset_dir:
        raise ConfigError("parameter 'dataset_dir' is empty (source: dataset); ./nl up generates a synthetic one")
    if not Path(dataset_dir).exists():
        raise ConfigError(f"parameter 'dataset_dir': {dataset_dir} does not exist")
    try:
        ds = load_dataset(dataset_dir, task)
    except (DataFormatError, FileNotFoundError, ValueError) as exc:
        raise ConfigError(f"parameter 'dataset_dir': {exc}") from None
    for what, why in ds.skipped:
        log(f"skipped {what}: {why}")
    pids = select_participants(participants, sorted({s.participant for s in ds.sessions}))
    demos = load_demonstrations(ds.root, task, participants=pids) if publish_demonstrations else []
    events, window_sets = [], []
    t_shift, n_demos, n_windows = 0.0, 0, 0
    sessions = [s for s in ds.sessions if s.participant in pids]
    for s in sessions:
        ws = make_windows(s.times, s.values, stride=window_stride, sample_labels=s.sample_labels,
                          sample_episode=s.sample_episode, participant=s.participant, condition=s.condition,
                          session=s.key)
        if len(ws) == 0:
            log(f"{s.key}: no complete window, skipped")
            continue
        base = n_windows
        n_windows += len(ws)
        start = ws.end_time[0]
        for i in range(len(ws)):
            events.append((t_shift + ws.end_time[i] - start, 1, "window",
                           from_window_set(ws, i, base + i, "recording", synthetic=ds.synthetic)))
        window_sets.append(ws)
        for ep in (e for e in demos if e.participant == s.participant and episode_condition(e.episode_id) == s.condition):
            if s.clock_offset_s is None:
                idx = np.full(ep.n_steps, -1, np.int64)
            else:
                local = nearest_windows(ep.step_times + s.clock_offset_s, ws.end_time, max_lag_s)
                idx = np.where(local >= 0, local + base, -1)
            first = ep.step_times[0] + (s.clock_offset_s or 0.0)
            events.append((t_shift + first - start - 1e-3, 0, "demo", (ep, idx)))
            n_demos += 1
        t_shift += ws.end_time[-1] - start + 1.0
    events.sort(key=lambda e: (e[0], e[1]))
    summary = f"{len(sessions)} session(s) of {', '.join(pids)}, {n_windows} windows, {n_demos} demonstrations"
    return Schedule(events, n_demos, n_windows, summary, window_sets, demos, ds.synthetic)


def bag_schedule(bag: str, installed_type_hash, log=lambda text: None) -> Schedule:
    """``installed_type_hash(type) -> hash or None``: raw CDR replays only into the definition it was recorded with."""
    # lazy: recording.bag loads mcap; importing this module does not
    from neuroloop_nodes.recording.bag import BagError
    # lazy: recording.reader loads mcap; importing this module does not
    from neuroloop_nodes.recording.reader import BagReader

    try:
        reader = BagReader(bag)
    except BagError as exc:
        raise ConfigError(f"parameter 'bag': {exc}") from None
    for name in TOPIC_KINDS:
        t = reader.topics.get(name)
        if t is None or not t.type_description_hash:
            continue
        now = installed_type_hash(t.type)
        if now and now != t.type_description_hash:
            raise ConfigError(f"parameter 'bag': {name} was recorded as {t.type} {t.type_description_hash}, "
                              f"the installed definition is {now}; its raw messages cannot be replayed "
                              f"(record the bag again, or replay its dataset with source: dataset)")
    events, t_first = [], None
    for m in reader.messages(topics=list(TOPIC_KINDS)):  # streams, so a cut-off bag replays what it holds
        t = m.log_time_ns * 1e-9
        t_first = t if t_first is None else t_first
        events.append((t - t_first, 0, TOPIC_KINDS[m.topic], m.data))
    if not reader.complete:
        log(f"{bag}: bag is incomplete (no summary); replaying what it holds")
    events.sort(key=lambda e: (e[0], e[1]))
    n_demos = sum(1 for e in events if e[2] == "demo_raw")
    return Schedule(events, n_demos, sum(1 for e in events if e[2] == "window_raw"), f"bag {bag}")


class Pacer:
    """Which scheduled events are due at ``now`` (seconds since the stream started)."""

    def __init__(self, events: list, rate_factor: float, max_inflight: int, budget: int = 500):
        self.events, self.rate_factor, self.max_inflight, self.budget = events, rate_factor, max_inflight, budget
        self.cursor = 0

    @property
    def done(self) -> bool:
        return self.cursor >= len(self.events)

    def due(self, now: float, inflight: int) -> list:
        """The next due events (at most ``budget``, so other callbacks get their turn). ``inflight``:
        windows published but not decoded yet (rate 0 stops at ``max_inflight`` of them)."""
        out = []
        while self.cursor < len(self.events) and len(out) < self.budget:
            t, _, kind, payload = self.events[self.cursor]
            if self.rate_factor > 0 and t / self.rate_factor > now:
                break
            if self.rate_factor == 0 and kind.startswith("window") and inflight >= self.max_inflight:
                break  # flow control: let the decoder catch up
            out.append((kind, payload))
            inflight += kind.startswith("window")
            self.cursor += 1
        return out
