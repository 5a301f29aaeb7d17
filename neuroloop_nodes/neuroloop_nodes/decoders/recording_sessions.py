"""A lab's own calibration sessions as labelled windows: SNIRF or XDF recordings, each with what the
participant watched, become the WindowSet that ``./nl decoders evaluate`` and ``train`` take.

    ./nl decoders evaluate --recordings s1.snirf s2.snirf --channel-map map.yaml --granularity binary
    ./nl decoders train --recordings s1.snirf s2.snirf --channel-map map.yaml --granularity binary --out DEC

Labels come from the recording itself (``--labels markers``: a marker stream's samples, or SNIRF
stim names, whose text is the label: ``0``/``1`` binary, ``0``/``1``/``2`` ternary, a number in
[0, 1] continuous; other markers, ``grasp`` say, are ignored) or from a CSV beside each recording
(``--labels csv``: ``<recording stem>.labels.csv`` with columns ``time,label``, time in the recording's
seconds). A window takes the label of the last label at or before its end minus ``label_delay_s`` (the
haemodynamic delay the loop credits), if that label is at most ``label_max_age_s`` older; other windows
are unlabelled and not trained on. Each recording is one session; its participant is the SNIRF
file's SubjectID, else the file name up to its first ``_`` (``p07_run2.xdf`` -> ``p07``).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from neuroloop_nodes.data.errors import RecordingError
from neuroloop_nodes.data.features import NormaliserSpec, WindowSet, normalise_session
from neuroloop_nodes.data.montage import read_channel_map, signal_scale
from neuroloop_nodes.data.recordings import Recording, read_snirf, read_xdf, recording_windows
from neuroloop_nodes.decoders.job_config import LABEL_SOURCES, RecordingLabelsConfig
from neuroloop_nodes.defaults import WINDOW_STRIDE_SAMPLES
from neuroloop_nodes.types import Granularity

__all__ = ["LABEL_SOURCES", "RecordingLabelsConfig", "recording_session_windows", "artifact_extra"]

def _label_value(text: str, g: Granularity) -> float | None:
    """The label a marker's text names for granularity ``g``, or None (not a label marker)."""
    try:
        v = float(str(text).strip())
    except ValueError:
        return None
    if g is Granularity.CONTINUOUS:
        return v if 0.0 <= v <= 1.0 else None
    allowed = (0, 1) if g is Granularity.BINARY else (0, 1, 2)
    return v if v in allowed else None


def _csv_labels(path: Path, g: Granularity) -> list[tuple[float, float]]:
    if not path.is_file():
        raise RecordingError(f"labels file not found: {path} (with --labels csv, each recording's labels are "
                             f"<recording stem>.labels.csv beside it, columns time,label)")
    out = []
    with path.open(newline="") as fh:
        rows = csv.DictReader(fh)
        if not rows.fieldnames or not {"time", "label"} <= set(rows.fieldnames):
            raise RecordingError(f"{path}: expected columns time,label, got {rows.fieldnames}")
        for i, row in enumerate(rows, start=2):
            try:
                t = float(row["time"])
            except (TypeError, ValueError):
                raise RecordingError(f"{path}: row {i}, column 'time': expected seconds, got {row['time']!r}") from None
            v = _label_value(row["label"], g)
            if v is None:
                want = "a number in [0, 1]" if g is Granularity.CONTINUOUS else \
                    ("0 or 1" if g is Granularity.BINARY else "0, 1 or 2")
                raise RecordingError(f"{path}: row {i}, column 'label': expected {want} ({g.value}), got {row['label']!r}")
            out.append((t, v))
    return sorted(out)


def _participant(rec: Recording) -> str:
    if rec.path.suffix.lower() == ".snirf":
        # h5py only for SNIRF files
        import h5py

        with h5py.File(rec.path, "r") as f:
            sid = f.get("nirs/metaDataTags/SubjectID")
            if sid is not None:
                v = sid[()]
                v = v.decode() if isinstance(v, bytes) else str(v)
                if v.strip():
                    return v.strip()
    return rec.path.stem.split("_")[0]


def _label_windows(ws: WindowSet, labels: list[tuple[float, float]], delay_s: float, max_age_s: float) -> np.ndarray:
    y = np.full(len(ws), np.nan)
    if not labels:
        return y
    lt = np.array([t for t, _ in labels])
    lv = np.array([v for _, v in labels])
    at = ws.end_time - delay_s
    i = np.searchsorted(lt, at + 1e-9, side="right") - 1
    ok = (i >= 0) & (at - lt[np.clip(i, 0, None)] <= max_age_s)
    y[ok] = lv[i[ok]]
    return y


def recording_session_windows(paths, granularity: str, how: RecordingLabelsConfig, stride: int = WINDOW_STRIDE_SAMPLES,
                              normaliser: NormaliserSpec | None = None,
                              log=lambda text: None) -> tuple[WindowSet, list[Recording]]:
    """The labelled windows of every recording (one session each) and the recordings."""
    g = Granularity(granularity)
    channel_map, labels, delay_s, max_age_s = how.channel_map, how.labels, how.label_delay_s, how.label_max_age_s
    if not paths:
        raise RecordingError("--recordings: give at least one SNIRF or XDF recording")
    cmap = read_channel_map(channel_map) if channel_map else None
    parts, recs = [], []
    for p in map(Path, paths):
        if p.suffix.lower() == ".snirf":
            if cmap is None:
                raise RecordingError(f"{p}: a SNIRF recording needs --channel-map (which channel feeds each feature "
                                     "channel; ./nl inspect FILE --map-template MAP writes one)")
            rec = read_snirf(p, cmap)
        elif p.suffix.lower() == ".xdf":
            rec = read_xdf(p, stream_name=how.xdf_stream, channel_map=cmap)
        else:
            raise RecordingError(f"{p}: expected a .snirf or .xdf recording")
        for note in rec.notes:
            log(note)
        if recs and rec.channels != recs[0].channels:
            raise RecordingError(f"{p}: montage {list(rec.channels)} differs from {recs[0].path}'s "
                                 f"{list(recs[0].channels)}: one decoder is trained on one montage")
        if recs and rec.unit != recs[0].unit:
            raise RecordingError(f"{p}: holds {rec.unit or 'an unrecorded unit'}, {recs[0].path} "
                                 f"{recs[0].unit or 'an unrecorded unit'}: one decoder is trained on one unit")
        who = _participant(rec)
        ws = recording_windows(rec, stride, who, p.name)
        if len(ws):
            ws.features = normalise_session(ws.features, ws.end_time, normaliser or NormaliserSpec("none"))
        events = _csv_labels(p.with_suffix(".labels.csv"), g) \
            if labels == "csv" else [(t, v) for t, v in ((t, _label_value(m, g)) for t, m in rec.markers) if v is not None]
        y = _label_windows(ws, events, delay_s, max_age_s)
        ws.labels = {g.value: y}
        ws.condition = np.full(len(ws), "RW", dtype=object)  # watched: the passive interaction task
        log(f"{p.name}: participant {who}, {len(ws)} windows, {int(np.isfinite(y).sum())} labelled from "
            f"{len(events)} label(s) ({labels})")
        if not np.isfinite(y).any():
            raise RecordingError(f"{p}: no window has a label ({len(events)} {g.value} label(s) from {labels}; a window "
                                 f"takes the last label at or before its end minus {delay_s:g} s, if at most "
                                 f"{max_age_s:g} s older)")
        parts.append(ws.subset(np.isfinite(y)))
        recs.append(rec)
    return WindowSet.concat(parts, parts[0].spec), recs


def artifact_extra(ws: WindowSet, recs: list[Recording], how: RecordingLabelsConfig) -> dict:
    """What a decoder trained on recordings records beside the model: the montage, the unit and the
    per-channel scale it was trained on (the replay refuses another; data/montage.py check_scale),
    and where its labels came from."""
    channel_map, delay_s, labels = how.channel_map, how.label_delay_s, how.labels
    sources = read_channel_map(channel_map).channels if channel_map else {c: c for c in ws.spec.channels}
    return {"recordings": [str(r.path) for r in recs], "channel_map": str(channel_map),
            "montage": list(ws.spec.channels), "montage_sources": sources, "input_unit": recs[0].unit,
            "input_scale": signal_scale(ws.samples, ws.spec.channels), "label_source": labels,
            "label_delay_s": delay_s, "synthetic_data": False}
