"""Synthetic dataset, fNIRS side of generators v1 and v2: a label-locked haemodynamic response
(``cfg``: a ``data.synthetic.SyntheticConfig``).

fNIRS side (per session, 8 channels): the neural drive is the per-step
ternary label (levels 0, 0.6, 1) mixed with the graded per-step error
(weight ``error_drive``; the error is scaled by the dataset's 95th percentile
and capped at 1; v1: class only), convolved with a double-gamma haemodynamic
response (peak ~5 s, per-participant jitter), mixed into the channels with a
per-participant gain (HbO positive, HbR negative and smaller; DSphi 10-40x
DSI), plus cardiac (~1.2 Hz), respiratory (~0.25 Hz) and Mayer (~0.1 Hz)
oscillations, a random-walk drift and sensor noise; then low-pass filtered
(the "processed" data are filtered) and sampled in bursts of 7 samples 65 ms
apart (5.2 Hz on average). ``label_strength`` scales the label-dependent
component relative to the noise; its default was tuned so LOPO MLP decoders
land near the published F1 (see decoders.decoder_cli). fNIRS and task clocks differ
per session by a random offset (60-140 s), recorded in the marker file.
"""

from __future__ import annotations

import numpy as np
from scipy import signal, stats

TERNARY_DRIVE = np.array([0.0, 0.6, 1.0])  # the neural drive of ternary labels 0, 1, 2


def hrf(fs: float, peak_s: float) -> np.ndarray:
    """Canonical double-gamma HRF sampled at fs, unit sum; peak near peak_s."""
    tt = np.arange(0, 30, 1 / fs)
    h = stats.gamma.pdf(tt, peak_s + 1) - stats.gamma.pdf(tt, peak_s + 11) / 6.0
    return h / h.sum()


def burst_times(t0: float, t1: float, rng: np.random.Generator, rate_hz: float) -> np.ndarray:
    period = 7 / rate_hz
    starts = np.arange(t0, t1, period)
    t = (starts[:, None] + 0.065 * np.arange(7)[None, :]).ravel()
    t = t + rng.normal(0, 0.004, t.shape)
    return np.sort(t[t < t1])


def label_locked_fnirs(rng, sample_t: np.ndarray, drive_t: np.ndarray, drive: np.ndarray, cfg) -> np.ndarray:
    """Modelled 8-channel fNIRS at sample_t given a neural drive sampled at drive_t (both seconds)."""
    fs = 20.0
    grid = np.arange(sample_t[0] - 30.0, sample_t[-1] + 1.0, 1 / fs)
    d = np.interp(grid, drive_t, drive, left=0.0, right=drive[-1])
    peak = cfg.hrf_peak_s + rng.normal(0, 0.5)
    resp = np.convolve(d, hrf(fs, peak))[: len(grid)]
    resp = resp - resp.mean()
    # per-participant spatial pattern: HbO +, HbR - (smaller), left/right gains
    side = rng.lognormal(0, 0.25, 2)
    o_d = np.array([1.0, -rng.uniform(0.3, 0.6)])
    gain = np.array([side[s] * o_d[k] for s in (0, 1) for _ in (0, 1) for k in (0, 1)])  # L_O_DSI, L_D_DSI, L_O_phi...
    phi_scale = rng.uniform(10, 40)
    unit = np.array([1.0, 1.0, phi_scale, phi_scale] * 2)
    n = len(grid)
    tt = grid - grid[0]
    f_card, f_resp, f_mayer = rng.uniform(1.0, 1.4), rng.uniform(0.2, 0.3), rng.uniform(0.08, 0.12)
    systemic = (0.5 * np.sin(2 * np.pi * f_card * tt + rng.uniform(0, 6.3))
                + 0.6 * np.sin(2 * np.pi * f_resp * tt + rng.uniform(0, 6.3))
                + 0.8 * np.sin(2 * np.pi * f_mayer * tt + 0.3 * np.cumsum(rng.normal(0, 0.02, n))))
    noise_lvl = rng.uniform(0.8, 1.2)
    out = np.empty((n, 8))
    b, a = signal.butter(4, 0.6 / (fs / 2))
    for c in range(8):
        drift = np.cumsum(rng.normal(0, 0.02, n))
        drift = drift - np.linspace(drift[0], drift[-1], n) + rng.normal(0, 1.0) + rng.normal(0, 0.01) * tt
        x = (cfg.label_strength * gain[c] * resp / (np.std(resp) + 1e-9) * 0.5
             + rng.uniform(0.5, 1.0) * systemic + 0.3 * drift + noise_lvl * rng.normal(0, 0.7, n))
        out[:, c] = signal.filtfilt(b, a, x) * unit[c]
    return np.column_stack([np.interp(sample_t, grid, out[:, c]) for c in range(8)])
