"""The three optimality labels of the robot domain (docs/design.md).

continuous: per step, Euclidean distance between the executed action and the
  scripted expert's action (whole 4-D action), min-max normalised to [0, 1]
  over a dataset before use (``normalise_continuous``).
binary (per episode): 0 = optimal (the episode succeeds), 1 = not optimal.
ternary (per episode): 0 = optimal (succeeds), 1 = suboptimal (fails with an
  accumulated deviation below the threshold), 2 = not optimal (fails, at or
  above it). The threshold is per interaction task and calibrated on data
  (``calibrate_threshold``: the median accumulated deviation of the failed
  episodes, so classes 1 and 2 split the failures evenly). The authors'
  200 / 120 were on a gripper-only sum (a bug) and do not transfer.

Label stamping (our decision, the authors did otherwise): by default every
step of an episode carries the episode's label (``Stamping.EPISODE``). The
authors stamped the label only from the largest-error step onward and left
earlier steps 0 (``Stamping.FROM_PEAK``, kept for reproduction). Why we do
not default to it: it calls the start of a failed episode "optimal" although
the label is defined by the whole episode, it moves the label boundary with
a noisy per-step argmax, and the haemodynamic response lags by seconds, so a
step-exact boundary cannot be decoded anyway. A window takes the label of
its last sample in both cases.
"""

from __future__ import annotations

from enum import Enum

import numpy as np


class Stamping(str, Enum):
    EPISODE = "episode"  # every step gets the episode label
    FROM_PEAK = "from_peak"  # authors: steps from the largest-error step onward; earlier 0


def episode_class(success: bool, accumulated_deviation: float, threshold: float) -> tuple[int, int]:
    """(binary, ternary) episode labels from outcome and accumulated deviation."""
    if success:
        return 0, 0
    return 1, (2 if accumulated_deviation >= threshold else 1)


def stamp(label: int, deviations: np.ndarray, stamping: Stamping | str = Stamping.EPISODE) -> np.ndarray:
    """Per-step labels (T,) int64 for an episode label under a stamping rule."""
    dev = np.asarray(deviations, dtype=np.float64)
    out = np.full(dev.shape[0], int(label), dtype=np.int64)
    if Stamping(stamping) is Stamping.FROM_PEAK and label != 0:
        out[: int(np.argmax(dev))] = 0
    return out


def calibrate_threshold(failed_accumulated_deviations: np.ndarray) -> float:
    """Median accumulated deviation of failed episodes (inf if there are none)."""
    v = np.asarray(failed_accumulated_deviations, dtype=np.float64)
    return float(np.median(v)) if v.size else float("inf")


def episode_labels(deviations: np.ndarray, success: bool, threshold: float,
                   stamping: Stamping | str = Stamping.EPISODE) -> dict[str, np.ndarray]:
    """Per-step labels of one episode: continuous (raw, not normalised), binary, ternary."""
    dev = np.asarray(deviations, dtype=np.float64)
    b, t = episode_class(bool(success), float(dev.sum()), threshold)
    return {"continuous": dev.copy(), "binary": stamp(b, dev, stamping), "ternary": stamp(t, dev, stamping)}


def normalise_continuous(values: list[np.ndarray]) -> tuple[list[np.ndarray], tuple[float, float]]:
    """Min-max normalise the continuous labels of a dataset jointly; returns (values, (min, max))."""
    allv = np.concatenate([np.asarray(v, dtype=np.float64).ravel() for v in values]) if values else np.zeros(0)
    lo, hi = (float(allv.min()), float(allv.max())) if allv.size else (0.0, 1.0)
    span = hi - lo if hi > lo else 1.0
    return [(np.asarray(v, dtype=np.float64) - lo) / span for v in values], (lo, hi)
