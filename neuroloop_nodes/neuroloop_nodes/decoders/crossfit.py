"""Cross-fitted neural feedback for the demonstration episodes (what the learner consumes).

Each participant's demonstrations are decoded by a model trained on the
*other* participants of the same task, so the feedback injected into the
learner has the error rate of a decoder meeting a new person, not the
optimistic in-sample one.

Step-to-window alignment: a step's task time is moved to the fNIRS clock by
the session's estimated clock offset (``Session.clock_offset_s``); the step
gets the feedback of the window (stride 1 on the 5.2 Hz grid) whose last
sample is nearest to that time, if it lies within ``max_lag_s``; otherwise
it gets none (class -1, confidence 0). This matches how the labels were
made: a window takes the label of its last sample, which is the label of
the task step nearest in time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from neuroloop_nodes.data.demonstrations import load_demonstrations
from neuroloop_nodes.data.features import make_windows
from neuroloop_nodes.data.loader import Dataset, load_dataset
from neuroloop_nodes.decoders.evaluation import dataset_windows
from neuroloop_nodes.decoders.noise import flip_labels, perturb_errors
from neuroloop_nodes.decoders.registry import create
from neuroloop_nodes.types import Episode, Feedback, Granularity, InteractionTask


def decode_demonstrations(data: str | Path | Dataset, task: InteractionTask | str, granularity: Granularity | str,
                          noise_tau: float = 0.0, seed: int = 0, decoder: str = "mlp", train_stride: int = 5,
                          max_lag_s: float = 0.5, regressor_noise_sigma: float | None = None,
                          progress: bool = False, fold_log: list | None = None, fitting: str = "crossfit",
                          **decoder_kwargs) -> list[tuple[Episode, Feedback]]:
    """[(Episode, Feedback)] for every demonstration episode of ``task``, cross-fitted by participant.

    noise_tau: classifier label-flip probability (uniform over the other
    classes); for the continuous granularity the same value is used as the
    standard deviation of Gaussian noise on the error estimate unless
    ``regressor_noise_sigma`` is given. Seeded by ``seed`` (decoder training
    uses ``seed`` too). ``fold_log``, if a list, receives one
    (participant, participants the decoding model was trained on) per fold.
    ``fitting``: "crossfit" (default, out of participant) or "in_sample" (the
    reference code's: one model trained on every participant, the decoded one
    included; leaky, for replicating the reference only).
    """
    if fitting not in ("crossfit", "in_sample"):
        raise ValueError(f"fitting must be 'crossfit' or 'in_sample', got {fitting!r}")
    from tqdm.auto import tqdm

    from neuroloop_nodes.decoders.mlp import MLPConfig

    g = Granularity(granularity)
    task = InteractionTask(task)
    ds = data if isinstance(data, Dataset) else load_dataset(data, task)
    if decoder == "mlp" and "config" not in decoder_kwargs:
        decoder_kwargs["config"] = MLPConfig(seed=seed)
    ws = dataset_windows(ds, stride=train_stride)
    participants = sorted({s.participant for s in ds.sessions})
    if len(participants) < 2:
        raise ValueError(f"cross-fitting needs at least 2 participants with labelled fNIRS, got {participants}")
    episodes = load_demonstrations(ds.root, task, participants=participants)
    rng = np.random.default_rng(seed)
    out: list[tuple[Episode, Feedback]] = []
    dec = None
    for pid in tqdm(participants, desc=f"{fitting} {g.value}", disable=not progress):
        train = ws.participant != pid if fitting == "crossfit" else np.ones(len(ws.participant), bool)
        if fitting == "crossfit" or dec is None:
            y = ws.labels[g.value][train]
            dec = create(decoder, granularity=g, **decoder_kwargs)
            dec.fit(ws.features[train], y, groups=ws.participant[train])
            dec.trained_on = sorted(set(ws.participant[train].tolist()))
        if fold_log is not None:
            fold_log.append((pid, list(dec.trained_on)))
        for s in [s for s in ds.sessions if s.participant == pid]:
            full = make_windows(s.times, s.values, stride=1)
            if len(full) == 0 or s.clock_offset_s is None:
                continue
            cls, conf, _, err = dec.decode_batch(full.features)
            for ep in (e for e in episodes if e.participant == pid and _cond(e) == s.condition):
                fb = _align(ep, s.clock_offset_s, full.end_time, cls, conf, err, g, max_lag_s)
                out.append((ep, fb))
    # noise after decoding, in a fixed order so results depend only on seed
    out.sort(key=lambda pair: pair[0].episode_id)
    sigma = noise_tau if regressor_noise_sigma is None else regressor_noise_sigma
    for _, fb in out:
        if g is Granularity.CONTINUOUS:
            has = np.isfinite(fb.error_estimate)
            fb.error_estimate[has] = perturb_errors(fb.error_estimate[has], sigma, rng).astype(np.float32)
        elif noise_tau > 0:
            fb.predicted_class = flip_labels(fb.predicted_class, g.n_classes, noise_tau, rng)
    return out


def _cond(ep: Episode) -> str:
    return "RW" if (ep.episode_id // 10000) % 10 == 0 else "RP"


def _align(ep: Episode, offset: float, end_time: np.ndarray, cls, conf, err, g: Granularity, max_lag_s: float) -> Feedback:
    t = ep.step_times + offset
    j = np.clip(np.searchsorted(end_time, t), 1, len(end_time) - 1) if len(end_time) > 1 else np.zeros(len(t), int)
    if len(end_time) > 1:
        j = np.where(np.abs(end_time[j - 1] - t) <= np.abs(end_time[j] - t), j - 1, j)
    near = np.abs(end_time[j] - t) <= max_lag_s
    pc = np.where(near, cls[j], -1).astype(np.int64)
    cf = np.where(near, conf[j], 0.0).astype(np.float32)
    ee = np.where(near, err[j], np.nan).astype(np.float32) if g is Granularity.CONTINUOUS else None
    if g is Granularity.CONTINUOUS:
        pc = np.full(len(t), -1, np.int64)
    return Feedback(g, pc, cf, ee)
