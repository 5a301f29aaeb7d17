"""Which window belongs to which step, and what an episode id encodes: the rules, written once.

The replay node (sources/recorded.py), the live LSL source (sources/live.py) and the offline
cross-fitting (decoders/crossfit.py) all import these, so a recorded, a live and an offline
window are matched to robot steps by the same rule.

- ``nearest``: per query time, the index of the reference time nearest to it, if within
  ``max_lag_s``; else -1. A tie goes to the earlier reference; the bound is inclusive.
  Demonstrations: queries = task-step times moved to the fNIRS clock, references = window
  ends. Live windows: queries = window ends minus the haemodynamic delay (loop clock),
  references = the online steps' loop-clock times.
- Demonstration episode ids are unique across a dataset: ``int(pid) * 100000 + c * 10000 +
  index`` with c = 0 for RW (passive) and 1 for RP (active).
"""

from __future__ import annotations

import numpy as np

CONDITION_CODE = {"RW": 0, "RP": 1}


def nearest(query: np.ndarray, reference: np.ndarray, max_lag_s: float) -> np.ndarray:
    """Per query time, the index of the nearest (sorted) reference time within max_lag_s, else -1."""
    query = np.asarray(query, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    if len(reference) == 0:
        return np.full(len(query), -1, np.int64)
    j = np.clip(np.searchsorted(reference, query), 0, len(reference) - 1)
    prev = np.clip(j - 1, 0, len(reference) - 1)
    j = np.where(np.abs(reference[prev] - query) <= np.abs(reference[j] - query), prev, j)
    return np.where(np.abs(reference[j] - query) <= max_lag_s, j, -1).astype(np.int64)


def nearest_windows(step_times: np.ndarray, end_times: np.ndarray, max_lag_s: float) -> np.ndarray:
    """Per step, the index of the window whose end is nearest in time (within max_lag_s), else -1."""
    return nearest(step_times, end_times, max_lag_s)


def episode_id(pid: str, cond: str, index: int) -> int:
    """The dataset-wide id of demonstration ``index`` of participant ``pid`` in condition ``cond``."""
    if cond not in CONDITION_CODE:
        raise ValueError(f"condition must be one of {sorted(CONDITION_CODE)}, got {cond!r}")
    return int(pid) * 100000 + CONDITION_CODE[cond] * 10000 + int(index)


def episode_condition(eid: int) -> str:
    """The condition code (RW / RP) a demonstration episode id encodes."""
    return "RW" if (int(eid) // 10000) % 10 == 0 else "RP"


def episode_participant(eid: int) -> str:
    """The 3-digit participant id a demonstration episode id encodes."""
    return f"{int(eid) // 100000:03d}"
