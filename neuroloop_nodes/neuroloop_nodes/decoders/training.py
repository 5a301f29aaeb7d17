"""Training the decoders the loop uses: one on every participant but the held-out ones (the live
decoder meets the replayed participants as new people), and the per-participant bundle of
`./nl up` (decoders/per_participant.py). Used by `./nl up`'s prepare step (tools/prepare.py) and by
the decoder node when it trains at start (factory.build with ``train_dataset``)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from neuroloop_nodes.decoders.per_participant import PerParticipantDecoder
from neuroloop_nodes.decoders.registry import create
from neuroloop_nodes.defaults import CALIBRATION_SESSION_FRACTION, DECODER, WINDOW_STRIDE_SAMPLES

__all__ = ["train_decoder_without", "train_per_participant"]


def train_decoder_without(dataset: str | Path, task: str, granularity: str, held_out: set[str],
                          out: str | Path | None = None, log: bool = False, decoder: str = DECODER,
                          decoder_params: dict | None = None):
    """Train a registered decoder on every participant of ``task`` except ``held_out``.

    The live decoder then meets the replayed participants as new people, as
    the offline cross-fitting does (decoders/crossfit.py). With ``out``, saves it and returns the
    artifact's path; without, returns the decoder.
    """
    # lazy: data.loader loads pandas; importing this module does not
    from neuroloop_nodes.data.loader import load_dataset
    # lazy: decoders.evaluation loads sklearn and scipy; importing this module does not
    from neuroloop_nodes.decoders.evaluation import dataset_windows

    ws = dataset_windows(load_dataset(dataset, task), stride=WINDOW_STRIDE_SAMPLES)
    mask = ~np.isin(ws.participant.astype(str), sorted(held_out))
    if not mask.any():
        raise ValueError(f"no participants left to train the decoder on (holding out {sorted(held_out)})")
    if log:
        print(f"[prepare] training the {granularity} decoder on {sorted(set(ws.participant[mask]))} "
              f"(held out: {sorted(held_out) or 'none'})", file=sys.stderr, flush=True)
    d = create(decoder, granularity=granularity, **(decoder_params or {}))
    d.fit(ws.features[mask], ws.labels[granularity][mask], groups=ws.participant[mask])
    d.trained_on = sorted(set(ws.participant[mask].tolist()))
    if out is None:
        return d
    return d.save(out, extra={"dataset": str(dataset), "task": task, "held_out": sorted(held_out)}).with_suffix("")


def train_per_participant(dataset: str | Path, task: str, granularity: str, fitting: str, out: str | Path,
                          calibration_fraction: float = CALIBRATION_SESSION_FRACTION, seed: int = 0, log: bool = False,
                          member_decoder: str = DECODER) -> Path:
    """Fit and save a per-participant decoder bundle (decoders/per_participant.py); returns its base path."""
    # lazy: data.loader loads pandas; importing this module does not
    from neuroloop_nodes.data.loader import load_dataset
    # lazy: decoders.evaluation loads sklearn and scipy; importing this module does not
    from neuroloop_nodes.decoders.evaluation import dataset_windows

    ws = dataset_windows(load_dataset(dataset, task), stride=WINDOW_STRIDE_SAMPLES)
    if log:
        print(f"[prepare] training one {granularity} {member_decoder} decoder per participant ({fitting}) on "
              f"{len(set(ws.participant))} participants; 2-3 minutes on a quiet 2-core machine, once", file=sys.stderr, flush=True)
    d = PerParticipantDecoder.fit_bundle(ws, granularity, fitting, member_decoder,
                                         calibration_fraction=calibration_fraction, seed=seed, progress=log)
    return d.save(out, extra={"dataset": str(dataset), "task": task}).with_suffix("")
