"""Uniform-grid windowing and the 48 window features (one implementation).

Why one module: the features a decoder is trained on and the features it is
fed at decode time must be computed by the same code, or a decoder silently
degrades. Training (``make_windows`` -> ``compute_features``) and the live
path (``MLPDecoder.decode(window)`` -> ``compute_features``) both end here,
and a ``FeatureSpec`` with a content hash travels with every artifact.

The recording is bursty (about 7 samples 65 ms apart, then ~0.9 s gaps), so
windows are cut from a uniform 5.2 Hz grid obtained by linear interpolation
inside contiguous segments; a gap longer than ``max_gap_s`` starts a new
segment, and no window crosses a segment or a session (the reference built
windows from non-contiguous samples that crossed participants).
"""

from __future__ import annotations

import functools

import hashlib
import json
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from neuroloop_nodes.data.errors import FeatureError
from neuroloop_nodes.defaults import FNIRS_SAMPLE_RATE_HZ, WINDOW_STRIDE_SAMPLES
from neuroloop_nodes.jit import njit

CHANNELS: tuple[str, ...] = (
    "L_O_DSI",
    "L_D_DSI",
    "L_O_DSphi",
    "L_D_DSphi",
    "R_O_DSI",
    "R_D_DSI",
    "R_O_DSphi",
    "R_D_DSphi",
)
STATS: tuple[str, ...] = ("mean", "std", "slope", "intercept", "skewness", "kurtosis")


@dataclass(frozen=True)
class FeatureSpec:
    """What a feature vector means: channels, statistics, window geometry.

    ``spec_id`` is a short hash of the content: artifacts store it and refuse
    to load against a different spec.
    """

    channels: tuple[str, ...] = CHANNELS
    stats: tuple[str, ...] = STATS
    sample_rate_hz: float = FNIRS_SAMPLE_RATE_HZ
    window_samples: int = 21  # 4 s at 5.2 Hz, the paper's window
    version: int = 1

    @property
    def n_features(self) -> int:
        return len(self.channels) * len(self.stats)

    @property
    def window_seconds(self) -> float:
        return (self.window_samples - 1) / self.sample_rate_hz

    @property
    def feature_names(self) -> list[str]:
        # Channel-major: all statistics of channel 0, then channel 1, ...
        return [f"{c}_{s}" for c in self.channels for s in self.stats]

    def to_dict(self) -> dict:
        return {
            "channels": list(self.channels),
            "stats": list(self.stats),
            "sample_rate_hz": self.sample_rate_hz,
            "window_samples": self.window_samples,
            "version": self.version,
        }

    @classmethod
    def from_dict(cls, d: dict) -> "FeatureSpec":
        return cls(
            channels=tuple(d["channels"]),
            stats=tuple(d["stats"]),
            sample_rate_hz=float(d["sample_rate_hz"]),
            window_samples=int(d["window_samples"]),
            version=int(d["version"]),
        )

    @property
    def spec_id(self) -> str:
        blob = json.dumps(self.to_dict(), sort_keys=True).encode()
        return "fs1-" + hashlib.sha256(blob).hexdigest()[:12]


DEFAULT_SPEC = FeatureSpec()


@functools.lru_cache(maxsize=8)
def _time_axis(n: int, rate: float) -> tuple[float, np.ndarray, float]:
    """Window time axis (s from the window start): its mean, centred values and their sum of squares."""
    t = np.arange(n) / rate
    tc = t - t.mean()
    tc.flags.writeable = False
    return float(t.mean()), tc, float(np.sum(tc**2))


_KERNEL: list = []


def _moments_kernel():
    """The compiled per-channel statistics (mean, std, slope, intercept, skewness, kurtosis), or None."""
    if not _KERNEL:
        jit = njit()
        if jit is None:
            _KERNEL.append(None)
        else:
            @jit
            def moments(w, tc, tc_ss, t_mean):
                n, s, c = w.shape
                out = np.empty((n, c, 6))
                for i in range(n):
                    for j in range(c):
                        m = 0.0
                        for k in range(s):
                            m += w[i, k, j]
                        m /= s
                        m2 = m3 = m4 = sl = 0.0
                        for k in range(s):
                            d = w[i, k, j] - m
                            d2 = d * d
                            m2 += d2
                            m3 += d2 * d
                            m4 += d2 * d2
                            sl += tc[k] * d
                        m2 /= s
                        m3 /= s
                        m4 /= s
                        slope = sl / tc_ss
                        flat = m2 <= 1e-24 * max(1.0, m * m)
                        out[i, j, 0] = m
                        out[i, j, 1] = np.sqrt(m2)
                        out[i, j, 2] = slope
                        out[i, j, 3] = m - slope * t_mean
                        out[i, j, 4] = 0.0 if flat else m3 / (m2 * np.sqrt(m2))
                        out[i, j, 5] = 0.0 if flat else m4 / (m2 * m2) - 3.0
                return out
            _KERNEL.append(moments)
    return _KERNEL[0]


@functools.lru_cache(maxsize=8)
def _stat_order(stats: tuple[str, ...]) -> np.ndarray | None:
    """Columns of the kernel's output in ``stats`` order (None: already in order)."""
    if tuple(stats) == STATS:
        return None
    return np.array([STATS.index(s) for s in stats])


def compute_features(windows: np.ndarray, spec: FeatureSpec = DEFAULT_SPEC) -> np.ndarray:
    """Features of windows (N, window_samples, channels) -> (N, 48); (S, C) -> (48,).

    Per channel: mean, std (population), slope and intercept of a least-squares
    line against time in seconds from the window start, skewness and excess
    kurtosis (Fisher, biased, as scipy.stats defaults). A flat channel has
    undefined skewness/kurtosis; they are set to 0 rather than NaN so one dead
    channel does not poison a whole decode.
    """
    w = np.asarray(windows, dtype=np.float64)
    single = w.ndim == 2
    if single:
        w = w[None]
    if w.ndim != 3 or w.shape[1:] != (spec.window_samples, len(spec.channels)):
        raise FeatureError(
            f"window must have shape ({spec.window_samples}, {len(spec.channels)}) "
            f"(samples x channels {', '.join(spec.channels)}), got {np.shape(windows)}"
        )
    if not np.isfinite(w).all():
        bad = np.argwhere(~np.isfinite(w))[0]
        raise FeatureError(f"window contains NaN/inf (window {bad[0]}, sample {bad[1]}, channel {spec.channels[bad[2]]})")
    t_mean, tc, tc_ss = _time_axis(spec.window_samples, spec.sample_rate_hz)
    kernel = _moments_kernel()
    if kernel is not None:  # one compiled pass instead of ~25 numpy calls (one window: ~150 -> ~10 us)
        st = kernel(np.ascontiguousarray(w), tc, tc_ss, t_mean)
        order = _stat_order(spec.stats)
        feats = (st if order is None else st[:, :, order]).reshape(w.shape[0], -1)  # channel-major
        return feats[0] if single else feats
    # Plain array arithmetic, no einsum or errstate: one window is decoded per message, and
    # numpy's per-call overhead, not the arithmetic, is its cost (benchmarks/bench_decoders.py).
    mean = w.mean(axis=1)
    dev = w - mean[:, None, :]
    dev2 = dev * dev
    m2 = dev2.mean(axis=1)
    std = np.sqrt(m2)
    slope = (tc @ dev) / tc_ss
    intercept = mean - slope * t_mean
    flat = m2 <= 1e-24 * np.maximum(1.0, mean * mean)
    safe = np.where(flat, 1.0, m2)
    skew = (dev2 * dev).mean(axis=1) / (safe * np.sqrt(safe))
    kurt = (dev2 * dev2).mean(axis=1) / (safe * safe) - 3.0
    skew[flat] = 0.0
    kurt[flat] = 0.0
    table = {"mean": mean, "std": std, "slope": slope, "intercept": intercept, "skewness": skew, "kurtosis": kurt}
    feats = np.stack([table[s] for s in spec.stats], axis=2).reshape(w.shape[0], -1)  # channel-major
    return feats[0] if single else feats


@dataclass
class WindowSet:
    """Windows cut from one or more sessions, with their provenance.

    samples (N, S, C) raw window values on the uniform grid; features (N, 48);
    end_time (N,) fNIRS-clock seconds (POSIX) of each window's last sample;
    labels: granularity name -> (N,) label of the window's last sample (NaN
    where the sample has no label); participant, condition, session (N,) str;
    episode (N,) task episode of the last sample (-1 = none).
    """

    spec: FeatureSpec
    samples: np.ndarray
    features: np.ndarray
    end_time: np.ndarray
    participant: np.ndarray
    condition: np.ndarray
    session: np.ndarray
    episode: np.ndarray
    labels: dict[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.features.shape[0])

    def subset(self, mask: np.ndarray) -> "WindowSet":
        return WindowSet(
            self.spec,
            self.samples[mask],
            self.features[mask],
            self.end_time[mask],
            self.participant[mask],
            self.condition[mask],
            self.session[mask],
            self.episode[mask],
            {k: v[mask] for k, v in self.labels.items()},
        )

    @staticmethod
    def concat(sets: list["WindowSet"], spec: FeatureSpec = DEFAULT_SPEC) -> "WindowSet":
        sets = [s for s in sets if len(s)]
        if not sets:
            return empty_windows(spec)
        keys = set.intersection(*(set(s.labels) for s in sets))
        return WindowSet(
            sets[0].spec,
            *(np.concatenate([getattr(s, a) for s in sets]) for a in
              ("samples", "features", "end_time", "participant", "condition", "session", "episode")),
            labels={k: np.concatenate([s.labels[k] for s in sets]) for k in sorted(keys)},
        )


def empty_windows(spec: FeatureSpec = DEFAULT_SPEC) -> WindowSet:
    c = len(spec.channels)
    return WindowSet(spec, np.zeros((0, spec.window_samples, c)), np.zeros((0, spec.n_features)), np.zeros(0),
                     np.zeros(0, str), np.zeros(0, str), np.zeros(0, str), np.zeros(0, np.int64), {})


def uniform_grid(times: np.ndarray, values: np.ndarray, rate_hz: float, max_gap_s: float = 2.0):
    """Resample irregular samples onto a uniform grid, segment by segment.

    times (M,) seconds, strictly increasing; values (M, C). Returns a list of
    (grid_times (K,), grid_values (K, C)), one per contiguous segment (gaps
    longer than max_gap_s split segments; nothing is interpolated across them).
    """
    times = np.asarray(times, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    if len(times) and np.any(np.diff(times) <= 0):
        i = int(np.argmax(np.diff(times) <= 0)) + 1
        raise FeatureError(f"sample times must be strictly increasing (sample {i})")
    cuts = np.flatnonzero(np.diff(times) > max_gap_s) + 1
    out = []
    for seg in np.split(np.arange(len(times)), cuts):
        if len(seg) < 2:
            continue
        t0, t1 = times[seg[0]], times[seg[-1]]
        grid = t0 + np.arange(int(np.floor((t1 - t0) * rate_hz)) + 1) / rate_hz
        vals = np.column_stack([np.interp(grid, times[seg], values[seg, c]) for c in range(values.shape[1])])
        out.append((grid, vals))
    return out


def make_windows(
    times: np.ndarray,
    values: np.ndarray,
    spec: FeatureSpec = DEFAULT_SPEC,
    stride: int = WINDOW_STRIDE_SAMPLES,
    sample_labels: dict[str, np.ndarray] | None = None,
    sample_episode: np.ndarray | None = None,
    participant: str = "",
    condition: str = "",
    session: str = "",
    max_gap_s: float = 2.0,
) -> WindowSet:
    """Cut one session into overlapping windows on the uniform grid.

    Labels: each grid sample takes the label of the last raw sample at or
    before it (as-of join), and a window takes the label of its last sample
    (docs/design.md). ``stride`` is in grid samples (5 = about 1 s).
    """
    if stride < 1:
        raise FeatureError(f"stride must be >= 1, got {stride}")
    times = np.asarray(times, dtype=np.float64)
    S = spec.window_samples
    parts = []
    for grid, vals in uniform_grid(times, values, spec.sample_rate_hz, max_gap_s):
        if len(grid) < S:
            continue
        ends = np.arange(S - 1, len(grid), stride)
        idx = ends[:, None] - np.arange(S - 1, -1, -1)[None, :]
        win = vals[idx]
        # as-of: index of the last raw sample at or before each window end
        raw_i = np.searchsorted(times, grid[ends] + 1e-9, side="right") - 1
        labels = {k: np.asarray(v, dtype=np.float64)[raw_i] for k, v in (sample_labels or {}).items()}
        ep = (np.asarray(sample_episode)[raw_i].astype(np.int64) if sample_episode is not None
              else np.full(len(ends), -1, np.int64))
        n = len(ends)
        parts.append(WindowSet(spec, win, compute_features(win, spec), grid[ends],
                               np.full(n, participant, dtype=object), np.full(n, condition, dtype=object),
                               np.full(n, session, dtype=object), ep, labels))
    return WindowSet.concat(parts, spec) if parts else empty_windows(spec)


def frame_to_arrays(df: pd.DataFrame, spec: FeatureSpec = DEFAULT_SPEC) -> tuple[np.ndarray, np.ndarray]:
    """(times in POSIX seconds, values (M, C)) from a frame with 'time' and channel columns."""
    t = pd.to_datetime(df["time"]).astype("int64").to_numpy() / 1e9
    return t, df[list(spec.channels)].to_numpy(dtype=np.float64)


# ----------------------------------------------------------------------------- per-session normalisation

NORMALISERS = ("session_causal", "none")


@dataclass(frozen=True)
class NormaliserSpec:
    """Label-free, causal per-session feature normalisation, as it runs live.

    Why: participants differ by channel offsets, trends and gains as much as
    the classes differ, and a pooled scaler cannot remove that. Each
    session's features are z-scored by running statistics of that session
    alone: an expanding mean/variance from the session start (the baseline),
    blending into an exponentially weighted one with time constant ``tau_s``
    (tracks slow drift). A window's statistics include itself and earlier
    windows only, and the weights are by elapsed time, so stride-1 (live)
    and stride-5 (training) streams get nearly the same statistics.
    """

    method: str = "session_causal"  # session_causal | none
    tau_s: float = 120.0
    clip: float = 8.0

    def __post_init__(self):
        if self.method not in NORMALISERS:
            raise FeatureError(f"normaliser 'method' must be one of {list(NORMALISERS)}, got {self.method!r}")
        if not self.tau_s > 0 or not self.clip > 0:
            raise FeatureError(f"normaliser 'tau_s' and 'clip' must be > 0, got {self.tau_s}, {self.clip}")

    def to_dict(self) -> dict:
        return {"method": self.method, "tau_s": self.tau_s, "clip": self.clip}

    @classmethod
    def from_dict(cls, d: dict | None) -> "NormaliserSpec":
        d = d or {"method": "none"}
        unknown = set(d) - {"method", "tau_s", "clip"}
        if unknown:
            raise FeatureError(f"normaliser: unknown field(s) {sorted(unknown)}")
        return cls(**d)

    @property
    def spec_id(self) -> str:
        blob = json.dumps(self.to_dict(), sort_keys=True).encode()
        return "sn1-" + hashlib.sha256(blob).hexdigest()[:12]


NO_NORMALISER = NormaliserSpec("none")
SESSION_CAUSAL = NormaliserSpec()
# Off by default: on the default synthetic passive set, LOPO binary macro-F1 is 0.754 raw and 0.713
# session_causal (ternary 0.484 / 0.478); see docs/results/decoders/README.md.
DEFAULT_NORMALISER = NO_NORMALISER


class SessionNormaliser:
    """Running per-feature statistics of one session/stream; ``__call__`` normalises causally.

    A window whose end time is not after the last one seen (a re-sent or
    out-of-order window) is normalised with the current statistics and does
    not update them.
    """

    def __init__(self, spec: NormaliserSpec = SESSION_CAUSAL):
        self.spec = spec
        self.mean = self.var = None
        self.t_first = self.t_last = None
        self.n = 0

    def update(self, x: np.ndarray, t: float) -> None:
        x = np.asarray(x, dtype=np.float64)
        if self.mean is None:
            self.mean, self.var, self.t_first, self.t_last, self.n = x.copy(), np.zeros_like(x), t, t, 1
            return
        dt = t - self.t_last
        if not dt > 0:
            return
        elapsed = self.t_last - self.t_first + dt
        w = max(dt / (elapsed + dt), 1.0 - np.exp(-dt / self.spec.tau_s))  # expanding, then exponential
        d = x - self.mean
        self.mean = self.mean + w * d
        self.var = (1.0 - w) * (self.var + w * d * d)
        self.t_last, self.n = t, self.n + 1

    def transform(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        if self.spec.method == "none":
            return x
        if self.mean is None:
            return np.zeros_like(x)
        scale = np.sqrt(self.var) + 1e-6 * (np.abs(self.mean) + 1e-12)
        z = np.where(self.var > 0, (x - self.mean) / scale, 0.0)
        return np.clip(z, -self.spec.clip, self.spec.clip)

    def __call__(self, x: np.ndarray, t: float) -> np.ndarray:
        """Update with this window (time t, seconds) and return its normalised features."""
        if self.spec.method == "none":
            return np.asarray(x, dtype=np.float64)
        self.update(x, t)
        return self.transform(x)


def normalise_session(features: np.ndarray, end_time: np.ndarray, spec: NormaliserSpec = SESSION_CAUSAL) -> np.ndarray:
    """Causally normalised features (N, F) of ONE session's windows, in time order of ``end_time``."""
    features = np.asarray(features, dtype=np.float64)
    if spec.method == "none" or len(features) == 0:
        return features.copy()
    order = np.argsort(end_time, kind="stable")
    norm = SessionNormaliser(spec)
    out = np.empty_like(features)
    for i in order:
        out[i] = norm(features[i], float(end_time[i]))
    return out


def normalise_windows(ws: "WindowSet", spec: NormaliserSpec = SESSION_CAUSAL) -> "WindowSet":
    """A copy of ``ws`` whose features are normalised session by session (``normalise_session``)."""
    out = ws.subset(np.ones(len(ws), bool))
    for key in np.unique(ws.session.astype(str)) if len(ws) else []:
        m = ws.session.astype(str) == key
        out.features[m] = normalise_session(ws.features[m], ws.end_time[m], spec)
    return out
