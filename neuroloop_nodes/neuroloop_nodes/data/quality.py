"""Bad stretches of a real recording: NaN or inf samples and flat (stuck, saturated or unplugged)
channels become gaps that no window spans, counted and named per channel, instead of refusing the
file. Written by hand: a few lines of run-length logic over the samples; MNE's annotations would
need a Raw object the XDF path does not have."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BadStretch", "find_bad_stretches", "good_segments", "describe"]

FLAT_MIN_S = 1.0  # a channel exactly constant this long is flat (a live fNIRS channel never is)


@dataclass(frozen=True)
class BadStretch:
    channel: str
    kind: str  # "NaN" (NaN or inf) | "flat"
    start_s: float  # recording time of its first and last sample
    end_s: float
    samples: int


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index runs where ``mask`` is true."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def find_bad_stretches(times: np.ndarray, values: np.ndarray, channels, flat_min_s: float = FLAT_MIN_S
                       ) -> tuple[np.ndarray, list[BadStretch]]:
    """(bad (M,) bool: the sample is in some channel's bad stretch, the stretches)."""
    times = np.asarray(times, np.float64)
    values = np.asarray(values, np.float64)
    bad = np.zeros(len(times), bool)
    out: list[BadStretch] = []
    for c, name in enumerate(channels):
        x = values[:, c]
        nan = ~np.isfinite(x)
        for a, b in _runs(nan):
            out.append(BadStretch(name, "NaN", float(times[a]), float(times[b - 1]), b - a))
            bad[a:b] = True
        # flat: runs of samples equal to the one before (finite ones); the run includes its first sample
        same = np.zeros(len(x), bool)
        same[1:] = (x[1:] == x[:-1]) & ~nan[1:] & ~nan[:-1]
        for a, b in _runs(same):
            a -= 1
            if times[b - 1] - times[a] >= flat_min_s:
                out.append(BadStretch(name, "flat", float(times[a]), float(times[b - 1]), b - a))
                bad[a:b] = True
    out.sort(key=lambda s: (s.start_s, s.channel))
    return bad, out


def good_segments(times: np.ndarray, values: np.ndarray, bad: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The runs of good samples, each (times, values): windows are cut from each alone."""
    return [(times[a:b], values[a:b]) for a, b in _runs(~np.asarray(bad, bool))]


def describe(stretches: list[BadStretch], t0: float = 0.0, limit: int = 3) -> str:
    """One line per channel: how many stretches of which kind, how long, where the first ones start."""
    by: dict[str, list[BadStretch]] = {}
    for s in stretches:
        by.setdefault(s.channel, []).append(s)
    lines = []
    for ch, ss in by.items():
        kinds = ", ".join(f"{sum(1 for s in ss if s.kind == k)} {k}" for k in ("NaN", "flat") if any(s.kind == k for s in ss))
        where = ", ".join(f"{s.kind} {s.start_s - t0:.1f}-{s.end_s - t0:.1f} s ({s.samples} samples)" for s in ss[:limit])
        more = f", and {len(ss) - limit} more" if len(ss) > limit else ""
        lines.append(f"channel {ch}: {kinds} stretch(es): {where}{more}")
    return "; ".join(lines)
