"""A participant's haemodynamic response that depends only on what the participant has seen so far.

Shared by the dataset generator (generator v3, ``data/synthetic.py``) and the live simulated
participant (``sources/participant.py``, ``model: causal``), so a decoder trained on v3 data meets
the same process online. docs/design.md section 7 gives the equations; in short:

- **drive** of step k (seen at time t_k): ``d_k = error_weight * min(e_k / error_scale, 1)
  + sum of the weights of the events seen at step k``, where e_k is the step's action deviation
  from the scripted expert and the events are grasp, lift, drop, success and failure (the episode
  ends without success), each detected from the observations up to step k only (``step_events``);
- **evoked response** at time s: ``r(s) = response_scale * sum_{k: t_k <= s} d_k h(s - t_k)``, h
  the canonical double-gamma HRF with the participant's own peak delay, truncated at 30 s;
- **channels**: ``x_c(s) = label_strength * 0.5 * gain_c * r(s) + systemic_c(s) + 0.3 drift_c(s)
  + sensor_c(s)``, times the channel's unit (DSphi 10-40x DSI), where the systemic part is
  respiratory and Mayer oscillations, the drift an Ornstein-Uhlenbeck process and the sensor
  noise a short-memory AR(1) process, all advanced sample by sample.

Nothing in it looks ahead: no zero-phase filter, no session mean or standard deviation, no
interpolation of the drive between steps. Scales that must be fixed in advance (``error_scale``,
``response_scale``) are properties of the model, written to the dataset's marker file. Written by
hand: the physiology is this project's model, not a library's.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import stats

from neuroloop_nodes.configbase import ConfigError
from neuroloop_nodes.defaults import FNIRS_SAMPLE_RATE_HZ, HRF_PEAK_S, LABEL_STRENGTH

__all__ = ["EVENTS", "DriveModel", "Physiology", "CausalSignal", "step_events", "step_drive", "hrf", "BurstClock"]

EVENTS = ("grasp", "lift", "drop", "success", "failure")
HRF_SPAN_S = 30.0
N_CHANNELS = 8


@dataclass
class DriveModel:
    """What the participant reacts to, in units of "steps of the largest action error"."""

    error_weight: float = 1.0
    error_scale: float = 1.0  # the action error that counts as 1 (generator: the dataset's 95th percentile)
    event_weights: dict[str, float] = field(default_factory=lambda: {
        "grasp": -3.0, "lift": -3.0, "drop": 8.0, "success": -8.0, "failure": 8.0})

    def validate(self) -> None:
        unknown = set(self.event_weights) - set(EVENTS)
        if unknown:
            raise ConfigError(f"event_weights: unknown events {sorted(unknown)}; expected some of {list(EVENTS)}")
        if self.error_scale <= 0 or self.error_weight < 0:
            raise ConfigError(f"need error_scale > 0 and error_weight >= 0, got {self.error_scale}, {self.error_weight}")


def step_events(obs: np.ndarray, successes: np.ndarray, final: bool = True) -> dict[str, np.ndarray]:
    """Per-step event indicators (T,) of one Fetch pick-and-place episode.

    ``obs`` (T+1, 25) Fetch observations, ``successes`` (T,) info["is_success"] after each step.
    Event k uses obs[: k + 2] (the state the step led to) and successes[: k + 1] only. ``failure``
    marks the last step of an episode that ended without success; ``final=False`` when the
    episode may go on (nothing fails yet).
    """
    obs = np.asarray(obs, dtype=np.float64)
    succ = np.asarray(successes, dtype=bool)
    T = len(succ)
    grip, obj, fingers = obs[:, 0:3], obs[:, 3:6], obs[:, 9] + obs[:, 10]
    z0 = obj[0, 2]
    held = (np.linalg.norm(obj - grip, axis=1) < 0.03) & (fingers < 0.07)  # (T+1,) object between closed fingers
    up = obj[:, 2] > z0 + 0.02
    out = {e: np.zeros(T, dtype=bool) for e in EVENTS}
    ever_held = ever_up = ever_success = False
    for k in range(T):
        h, u = bool(held[k + 1]), bool(up[k + 1] and held[k + 1])
        if h and not ever_held:
            out["grasp"][k] = ever_held = True
        if u and not ever_up:
            out["lift"][k] = ever_up = True
        if held[k] and up[k] and not h and not succ[k]:  # it was held aloft and is not any more
            out["drop"][k] = True
        if succ[k] and not ever_success:
            out["success"][k] = ever_success = True
    if final and T and not succ[-1]:
        out["failure"][T - 1] = True
    return out


def step_drive(deviations: np.ndarray, events: dict[str, np.ndarray], model: DriveModel) -> np.ndarray:
    """The drive d_k of each step (see the module docstring)."""
    e = np.minimum(np.asarray(deviations, dtype=np.float64) / model.error_scale, 1.0)
    d = model.error_weight * e
    for name, w in model.event_weights.items():
        d = d + w * np.asarray(events[name], dtype=np.float64)
    return d


def hrf(tau: np.ndarray, peak_s: float) -> np.ndarray:
    """Canonical double-gamma HRF at lags tau (seconds): 0 for tau < 0 and beyond HRF_SPAN_S; unit area."""
    tau = np.asarray(tau, dtype=np.float64)
    h = stats.gamma.pdf(tau, peak_s + 1) - stats.gamma.pdf(tau, peak_s + 11) / 6.0
    return np.where((tau >= 0) & (tau < HRF_SPAN_S), h / (1.0 - 1.0 / 6.0), 0.0)


@dataclass
class Physiology:
    """One participant's fixed response parameters (drawn once per participant and session)."""

    peak_s: float = 5.0
    gains: tuple = (1.0, -0.45, 1.0, -0.45, 1.0, -0.45, 1.0, -0.45)  # per channel: HbO +, HbR - (smaller)
    units: tuple = (1.0, 1.0, 25.0, 25.0, 1.0, 1.0, 25.0, 25.0)  # DSI 1, DSphi 10-40
    systemic_weights: tuple = (0.75,) * N_CHANNELS
    f_resp: float = 0.25
    f_mayer: float = 0.1
    phases: tuple = (0.0, 0.0)
    noise_level: float = 1.0
    offsets: tuple = (0.0,) * N_CHANNELS

    @classmethod
    def draw(cls, rng: np.random.Generator, hrf_peak_s: float = HRF_PEAK_S) -> "Physiology":
        side = rng.lognormal(0, 0.25, 2)
        o_d = np.array([1.0, -rng.uniform(0.3, 0.6)])
        gains = tuple(float(side[s] * o_d[k]) for s in (0, 1) for _ in (0, 1) for k in (0, 1))
        phi = float(rng.uniform(10, 40))
        return cls(peak_s=float(hrf_peak_s + rng.normal(0, 0.5)), gains=gains, units=(1.0, 1.0, phi, phi) * 2,
                   systemic_weights=tuple(float(v) for v in rng.uniform(0.5, 1.0, N_CHANNELS)),
                   f_resp=float(rng.uniform(0.2, 0.3)), f_mayer=float(rng.uniform(0.08, 0.12)),
                   phases=tuple(float(v) for v in rng.uniform(0, 2 * np.pi, 2)),
                   noise_level=float(rng.uniform(0.8, 1.2)), offsets=tuple(float(v) for v in rng.normal(0, 1.0, N_CHANNELS)))

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict) -> "Physiology":
        try:
            return cls(**{k: (tuple(v) if isinstance(v, list) else float(v)) for k, v in d.items()})
        except TypeError as exc:
            raise ConfigError(f"physiology: {exc}; expected the keys {list(asdict(cls()))}") from None


class BurstClock:
    """fNIRS sample times in bursts of 7 samples 65 ms apart (5.2 Hz on average), continued across calls."""

    def __init__(self, t0: float, rng: np.random.Generator, rate_hz: float = FNIRS_SAMPLE_RATE_HZ):
        self.next_start, self.rng, self.period = float(t0), rng, 7 / rate_hz
        self.carry = np.zeros(0)

    def until(self, t1: float) -> np.ndarray:
        """The sample times before t1 not returned yet, increasing."""
        parts = [self.carry]
        while self.next_start < t1:
            b = self.next_start + 0.065 * np.arange(7) + self.rng.normal(0, 0.004, 7)
            parts.append(np.sort(b))
            self.next_start += self.period
        t = np.concatenate(parts)
        self.carry = t[t >= t1]
        return t[t < t1]


class CausalSignal:
    """A session's modelled 8-channel fNIRS, rendered forward in time as steps are seen.

    ``see(times, drive)`` adds steps (times increasing, after every step already seen);
    ``render(sample_times)`` returns the channels at sample times (increasing, after every sample
    already rendered, and at or before the last step seen or the horizon given to ``see``): a
    sample depends only on steps seen at or before it and on the noise so far.
    """

    def __init__(self, physiology: Physiology, rng: np.random.Generator, label_strength: float = LABEL_STRENGTH,
                 response_scale: float = 1.0):
        self.p, self.rng = physiology, rng
        self.amp = label_strength * 0.5 * np.asarray(physiology.gains) * response_scale
        self.step_t = np.zeros(0)
        self.step_d = np.zeros(0)
        self.horizon = -np.inf
        self.last_t = None
        self.drift = np.asarray(physiology.offsets, dtype=np.float64).copy()
        self.sensor = np.zeros(N_CHANNELS)
        self.mayer_phase = float(physiology.phases[1])

    def see(self, times: np.ndarray, drive: np.ndarray, horizon: float | None = None) -> None:
        times, drive = np.asarray(times, np.float64), np.asarray(drive, np.float64)
        if len(times) and (np.any(np.diff(times) < 0) or (len(self.step_t) and times[0] < self.step_t[-1])):
            raise ValueError("steps must be seen in time order")
        if len(times) and times[0] < self.horizon:
            raise ValueError(f"a step at {times[0]:.3f} s is before the rendered horizon {self.horizon:.3f} s")
        keep = self.step_t > (times[0] if len(times) else self.horizon) - HRF_SPAN_S - 1.0
        self.step_t = np.concatenate([self.step_t[keep], times])
        self.step_d = np.concatenate([self.step_d[keep], drive])
        ends = [self.horizon] + ([times[-1]] if len(times) else []) + ([horizon] if horizon is not None else [])
        self.horizon = max(ends)

    def evoked(self, sample_times: np.ndarray) -> np.ndarray:
        """r(s) / response_scale at the sample times (no noise), from the steps seen."""
        s = np.asarray(sample_times, np.float64)
        out = np.zeros(len(s))
        for a in range(0, len(s), 256):
            blk = s[a:a + 256]
            lo, hi = np.searchsorted(self.step_t, blk[0] - HRF_SPAN_S), np.searchsorted(self.step_t, blk[-1], "right")
            lag = blk[:, None] - self.step_t[None, lo:hi]
            out[a:a + 256] = hrf(lag, self.p.peak_s) @ self.step_d[lo:hi]
        return out

    def render(self, sample_times: np.ndarray, evoked: np.ndarray | None = None) -> np.ndarray:
        s = np.asarray(sample_times, np.float64)
        if len(s) == 0:
            return np.zeros((0, N_CHANNELS))
        if s[-1] > self.horizon + 1e-9:
            raise ValueError(f"cannot render to {s[-1]:.3f} s: steps are seen only up to {self.horizon:.3f} s")
        if self.last_t is not None and s[0] <= self.last_t:
            raise ValueError("samples must be rendered in time order")
        r = self.evoked(s) if evoked is None else np.asarray(evoked, np.float64)
        p, rng = self.p, self.rng
        out = np.empty((len(s), N_CHANNELS))
        sysw, units = np.asarray(p.systemic_weights), np.asarray(p.units)
        for j, t in enumerate(s):
            dt = 0.2 if self.last_t is None else t - self.last_t
            self.last_t = t
            self.mayer_phase += 2 * np.pi * p.f_mayer * dt + 0.3 * rng.normal(0, 0.02) * np.sqrt(dt / 0.05)
            systemic = 0.6 * np.sin(2 * np.pi * p.f_resp * t + p.phases[0]) + 0.8 * np.sin(self.mayer_phase)
            rho_d = np.exp(-dt / 30.0)  # drift: Ornstein-Uhlenbeck, 30 s memory
            self.drift = rho_d * self.drift + np.sqrt(1 - rho_d ** 2) * 1.0 * rng.standard_normal(N_CHANNELS)
            rho_s = np.exp(-dt / 0.3)  # sensor noise: AR(1), 0.3 s memory (the low-pass of processed data)
            self.sensor = rho_s * self.sensor + np.sqrt(1 - rho_s ** 2) * 0.5 * p.noise_level * rng.standard_normal(N_CHANNELS)
            out[j] = (self.amp * r[j] + sysw * systemic + 0.3 * self.drift + self.sensor) * units
        return out
