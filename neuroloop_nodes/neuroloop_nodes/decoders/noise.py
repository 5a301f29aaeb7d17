"""Decoder noise, as in the paper's noise ablation, seeded.

Classifiers: each prediction is replaced, with probability tau, by one of the
*other* classes chosen uniformly (so tau = 1 never returns the decoded class).
Regressor: Gaussian noise of standard deviation sigma on the error estimate,
clipped back to [0, 1]. Steps without feedback (class -1) are left alone.
"""

from __future__ import annotations

import numpy as np

from neuroloop_nodes.types import Feedback, Granularity


def flip_labels(classes: np.ndarray, n_classes: int, tau: float, rng: np.random.Generator) -> np.ndarray:
    """Copy of classes (int, -1 = none) with each valid entry flipped w.p. tau to another class."""
    if not 0.0 <= tau <= 1.0:
        raise ValueError(f"noise tau must be in [0, 1], got {tau}")
    c = np.asarray(classes, dtype=np.int64).copy()
    valid = c >= 0
    flip = valid & (rng.random(c.shape) < tau)
    if n_classes < 2:
        return c
    shift = rng.integers(1, n_classes, size=c.shape)  # 1..K-1: never the same class
    c[flip] = (c[flip] + shift[flip]) % n_classes
    return c


def perturb_errors(errors: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Error estimates plus N(0, sigma^2), clipped to [0, 1]; NaN stays NaN."""
    if sigma < 0:
        raise ValueError(f"regressor noise sigma must be >= 0, got {sigma}")
    e = np.asarray(errors, dtype=np.float64)
    return np.clip(e + rng.normal(0.0, sigma, e.shape), 0.0, 1.0) if sigma > 0 else e.copy()


def apply_noise(pairs: list, tau: float, rng: np.random.Generator, sigma: float | None = None) -> list:
    """(Episode, Feedback) pairs with decoder noise on copies of their feedback, in list order.

    Classifiers: labels flipped w.p. ``tau``; continuous: N(0, sigma^2) on the error estimate
    (``sigma`` defaults to ``tau``). The one place this loop lives: the cross-fitting, the sweep
    trials and the decoder node (one window at a time, same primitives) all add noise this way.
    """

    sigma = tau if sigma is None else sigma
    out = []
    for ep, fb in pairs:
        if fb is None:
            out.append((ep, fb))
            continue
        cls, err = fb.predicted_class.copy(), None if fb.error_estimate is None else fb.error_estimate.copy()
        if Granularity(fb.granularity) is Granularity.CONTINUOUS:
            has = np.isfinite(err)
            err[has] = perturb_errors(err[has], sigma, rng).astype(np.float32)
        elif tau > 0:
            cls = flip_labels(cls, Granularity(fb.granularity).n_classes, tau, rng)
        out.append((ep, Feedback(fb.granularity, cls, fb.confidence.copy(), err)))
    return out
