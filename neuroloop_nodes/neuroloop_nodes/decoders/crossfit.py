"""Neural feedback for the demonstration episodes (what the learner consumes), in three fitting modes.

Fitting modes (``FITTING_MODES``): which windows train the model that decodes participant p.
  in_sample   all participants, p included (the paper's; leaky: p's own windows are decoded by
              a model that saw them; for replication only).
  crossfit    every participant except p (p meets the decoder as a new person).
  calibrated  every participant except p, plus the first ``calibration_fraction`` of each of
              p's sessions (by time), as a real BCI calibrates on a new user. p's windows that
              start after that calibration part are decoded by this model; the calibration part
              itself (and windows overlapping its end) is decoded by the crossfit model, so no
              window is decoded by a model trained on it. Evaluation uses the rest only.
``fitting_split`` defines the splits (tests check them); ``decode_demonstrations`` and the
``evaluate`` CLI both use it.

Features are normalised per session, label-free and causally (data/features.py), the same way
the decoder node does live.

Step-to-window alignment: a step's task time is moved to the fNIRS clock by the session's
estimated clock offset (``Session.clock_offset_s``); the step gets the feedback of the window
(stride 1 on the 5.2 Hz grid) whose last sample is nearest to that time, if it lies within
``max_lag_s``; otherwise none (class -1, confidence 0). A window takes the label of its last
sample, which is the label of the task step nearest in time.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from neuroloop_nodes.data.alignment import episode_condition, nearest_windows
from neuroloop_nodes.data.demonstrations import load_demonstrations
from neuroloop_nodes.data.features import DEFAULT_NORMALISER, DEFAULT_SPEC, NormaliserSpec, WindowSet, make_windows, normalise_session
from neuroloop_nodes.data.loader import Dataset, load_dataset
from neuroloop_nodes.decoders.evaluation import dataset_windows, metrics
from neuroloop_nodes.decoders.lda import LDAConfig
from neuroloop_nodes.decoders.mlp import MLPConfig
from neuroloop_nodes.decoders.noise import apply_noise
from neuroloop_nodes.decoders.protocol import FeatureDecoder
from neuroloop_nodes.decoders.registry import create
from neuroloop_nodes.defaults import (CALIBRATION_SESSION_FRACTION, CALIBRATION_WEIGHT, DECODER, FITTING, MAX_LAG_S,
                                      WINDOW_STRIDE_SAMPLES)
from neuroloop_nodes.types import Episode, Feedback, Granularity, InteractionTask

FITTING_MODES = ("in_sample", "crossfit", "calibrated")


def calibration_ends(ws: WindowSet, participant: str, fraction: float) -> dict[str, float]:
    """Per session of ``participant``: the fNIRS time at which its calibration part ends.

    The calibration part is the first ``fraction`` of the span of the session's labelled
    windows' end times (in ``ws``)."""
    out = {}
    for key in sorted(set(ws.session[ws.participant == participant].astype(str))):
        t = ws.end_time[ws.session.astype(str) == key]
        out[key] = float(t.min() + fraction * (t.max() - t.min()))
    return out


@dataclass
class Split:
    """Masks over a WindowSet for decoding participant ``participant`` in one fitting mode."""

    participant: str
    train: np.ndarray  # windows the model is trained on
    own_train: np.ndarray  # the part of ``train`` that is this participant's (calibration windows)
    evaluate: np.ndarray  # this participant's windows decoded and scored with this model
    cal_end: dict[str, float]  # session -> calibration end time (calibrated mode; else empty)


def fitting_split(ws: WindowSet, participant: str, mode: str,
                  calibration_fraction: float = CALIBRATION_SESSION_FRACTION) -> Split:
    """Train / evaluate masks for one participant under a fitting mode (see module docstring)."""
    if mode not in FITTING_MODES:
        raise ValueError(f"fitting mode must be one of {list(FITTING_MODES)}, got {mode!r}")
    if not 0 < calibration_fraction < 1:
        raise ValueError(f"calibration_fraction must be in (0, 1), got {calibration_fraction}")
    own = ws.participant == participant
    if mode == "in_sample":
        return Split(participant, np.ones(len(ws), bool), own.copy(), own.copy(), {})
    if mode == "crossfit":
        return Split(participant, ~own, np.zeros(len(ws), bool), own.copy(), {})
    cal_end = calibration_ends(ws, participant, calibration_fraction)
    ends = np.array([cal_end.get(k, -np.inf) for k in ws.session.astype(str)])
    start = ws.end_time - ws.spec.window_seconds
    own_train = own & (ws.end_time <= ends)
    evaluate = own & (start > ends)  # starts after the calibration part: shares no sample with it
    return Split(participant, ~own | own_train, own_train, evaluate, cal_end)


def fit_decoder(ws: WindowSet, split: Split, granularity: Granularity, decoder: str = DECODER,
                calibration_weight: int = CALIBRATION_WEIGHT, normaliser: NormaliserSpec = DEFAULT_NORMALISER, **decoder_kwargs):
    """Train a registered decoder on ``split.train``; own calibration windows repeated ``calibration_weight`` x."""
    idx = np.flatnonzero(split.train & ~split.own_train)
    if split.own_train.any() and not split.train.all():
        idx = np.concatenate([idx] + [np.flatnonzero(split.own_train)] * max(1, int(calibration_weight)))
    else:
        idx = np.flatnonzero(split.train)
    y = ws.labels[granularity.value][idx]
    if ws.spec != DEFAULT_SPEC:  # another montage's windows (a lab's recordings): its channels
        decoder_kwargs.setdefault("feature_spec", ws.spec)
    dec = create(decoder, granularity=granularity, **decoder_kwargs)
    if isinstance(dec, FeatureDecoder):
        dec.normaliser = normaliser  # recorded in the artifact: what the inputs were
    dec.fit(ws.features[idx], y, groups=ws.participant[idx])
    dec.trained_on = sorted(set(ws.participant[idx].tolist()))
    return dec


def evaluate_fitting(ws: WindowSet, granularity: Granularity | str, mode: str,
                     calibration_fraction: float = CALIBRATION_SESSION_FRACTION,
                     calibration_weight: int = CALIBRATION_WEIGHT, decoder: str = DECODER, progress: bool = False,
                     **decoder_kwargs) -> dict:
    """Metrics of one fitting mode on labelled windows: pooled and per participant (evaluate masks only)."""

    g = Granularity(granularity)
    ok = np.isfinite(ws.labels[g.value])
    ws = ws.subset(ok)
    y = ws.labels[g.value]
    participants = sorted(set(ws.participant.astype(str)))
    pred = np.full(len(ws), np.nan)
    scored = np.zeros(len(ws), bool)
    shared = fit_decoder(ws, fitting_split(ws, participants[0], "in_sample"), g, decoder, **decoder_kwargs) \
        if mode == "in_sample" else None
    per = {}
    for pid in tqdm(participants, desc=f"{mode} {g.value}", disable=not progress, leave=False):
        sp = fitting_split(ws, pid, mode, calibration_fraction)
        dec = shared or fit_decoder(ws, sp, g, decoder, calibration_weight, **decoder_kwargs)
        cls, _, _, err = dec.decode_batch(ws.features[sp.evaluate])
        p = err if g is Granularity.CONTINUOUS else cls
        pred[sp.evaluate] = p
        scored |= sp.evaluate
        if sp.evaluate.sum() > 1:
            per[pid] = metrics(g, y[sp.evaluate], p)
    return {"mode": mode, "granularity": g.value, "pooled": metrics(g, y[scored], pred[scored]),
            "participants": per}


def decode_demonstrations(data: str | Path | Dataset, task: InteractionTask | str, granularity: Granularity | str,
                          noise_tau: float = 0.0, seed: int = 0, decoder: str = DECODER, train_stride: int = WINDOW_STRIDE_SAMPLES,
                          max_lag_s: float = MAX_LAG_S, regressor_noise_sigma: float | None = None,
                          progress: bool = False, fold_log: list | None = None, fitting: str = FITTING,
                          calibration_fraction: float = CALIBRATION_SESSION_FRACTION, calibration_weight: int = CALIBRATION_WEIGHT,
                          normaliser: NormaliserSpec = DEFAULT_NORMALISER,
                          **decoder_kwargs) -> list[tuple[Episode, Feedback]]:
    """[(Episode, Feedback)] for every demonstration episode of ``task``, decoded in fitting mode ``fitting``.

    noise_tau: classifier label-flip probability (uniform over the other classes); for the
    continuous granularity the same value is used as the standard deviation of Gaussian noise on
    the error estimate unless ``regressor_noise_sigma`` is given. Seeded by ``seed`` (decoder
    training uses ``seed`` too). ``fold_log``, if a list, receives one (participant, participants
    the decoding model was trained on) per fold (calibrated: the calibrated model's).
    """

    g = Granularity(granularity)
    task = InteractionTask(task)
    if fitting not in FITTING_MODES:
        raise ValueError(f"fitting must be one of {list(FITTING_MODES)}, got {fitting!r}")
    ds = data if isinstance(data, Dataset) else load_dataset(data, task)
    if decoder == "mlp" and "config" not in decoder_kwargs:
        decoder_kwargs["config"] = MLPConfig(seed=seed)
    elif decoder == "lda" and "config" not in decoder_kwargs:
        decoder_kwargs["config"] = LDAConfig(seed=seed)
    ws = dataset_windows(ds, stride=train_stride, normaliser=normaliser)
    participants = sorted({s.participant for s in ds.sessions})
    if len(participants) < 2 and fitting != "in_sample":
        raise ValueError(f"fitting '{fitting}' needs at least 2 participants with labelled fNIRS, got {participants}")
    episodes = load_demonstrations(ds.root, task, participants=participants)
    rng = np.random.default_rng(seed)
    out: list[tuple[Episode, Feedback]] = []
    shared = fit_decoder(ws, fitting_split(ws, participants[0], "in_sample"), g, decoder,
                                normaliser=normaliser, **decoder_kwargs) \
        if fitting == "in_sample" else None
    for pid in tqdm(participants, desc=f"{fitting} {g.value}", disable=not progress):
        if shared is not None:
            dec, cal_dec, cal_end = shared, None, {}
        else:
            cross = fit_decoder(ws, fitting_split(ws, pid, "crossfit"), g, decoder, normaliser=normaliser,
                                **decoder_kwargs)
            if fitting == "calibrated":
                sp = fitting_split(ws, pid, "calibrated", calibration_fraction)
                dec = fit_decoder(ws, sp, g, decoder, calibration_weight, normaliser, **decoder_kwargs)
                cal_dec, cal_end = cross, sp.cal_end
            else:
                dec, cal_dec, cal_end = cross, None, {}
        if fold_log is not None:
            fold_log.append((pid, list(dec.trained_on)))
        for s in [s for s in ds.sessions if s.participant == pid]:
            full = make_windows(s.times, s.values, stride=1)
            if len(full) == 0 or s.clock_offset_s is None:
                continue
            feats = normalise_session(full.features, full.end_time, normaliser)
            cls, conf, _, err = dec.decode_batch(feats)
            if cal_dec is not None:
                # the calibration part (and windows overlapping its end): the out-of-participant model
                early = full.end_time - full.spec.window_seconds <= cal_end.get(s.key, -np.inf)
                if early.any():
                    c2, f2, _, e2 = cal_dec.decode_batch(feats[early])
                    cls, conf, err = cls.copy(), conf.copy(), err.copy()
                    cls[early], conf[early], err[early] = c2, f2, e2
            for ep in (e for e in episodes if e.participant == pid and episode_condition(e.episode_id) == s.condition):
                fb = _align(ep, s.clock_offset_s, full.end_time, cls, conf, err, g, max_lag_s)
                out.append((ep, fb))
    # noise after decoding, in a fixed order so results depend only on seed
    out.sort(key=lambda pair: pair[0].episode_id)
    out = apply_noise(out, noise_tau, rng, regressor_noise_sigma)
    return out


def _align(ep: Episode, offset: float, end_time: np.ndarray, cls, conf, err, g: Granularity, max_lag_s: float) -> Feedback:
    """Per step, the feedback of its nearest window (data/alignment.py), none beyond max_lag_s."""
    j = nearest_windows(ep.step_times + offset, end_time, max_lag_s)
    near = j >= 0
    j = np.maximum(j, 0)
    pc = np.where(near, cls[j], -1).astype(np.int64)
    cf = np.where(near, conf[j], 0.0).astype(np.float32)
    ee = np.where(near, err[j], np.nan).astype(np.float32) if g is Granularity.CONTINUOUS else None
    if g is Granularity.CONTINUOUS:
        pc = np.full(len(j), -1, np.int64)
    return Feedback(g, pc, cf, ee)
