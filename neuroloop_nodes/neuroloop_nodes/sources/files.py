"""The replay node's schedule of a lab's own recording (XDF or SNIRF, read by data/recordings.py): its
windows at their recorded times and its markers as task events; with the decoder it feeds, a
recording of another montage, unit or scale is refused before anything is published."""

from __future__ import annotations

from pathlib import Path

from neuroloop_nodes.data.features import DEFAULT_SPEC, FeatureSpec
from neuroloop_nodes.data.montage import check_scale
# re-exported: their home before data/recordings.py
from neuroloop_nodes.data.recordings import (XDF_STREAM_TYPE, Recording, RecordingError, read_channel_map,  # noqa: F401
                                             read_recording, read_snirf, read_xdf, recording_windows)
from neuroloop_nodes.sources.base import from_window_set
from neuroloop_nodes.sources.recorded import Schedule

__all__ = ["Recording", "RecordingError", "read_xdf", "read_snirf", "read_channel_map", "read_recording",
           "file_schedule", "recording_windows", "montage_of", "XDF_STREAM_TYPE"]


def _artifact_meta(decoder_artifact: str) -> dict:
    # the registry reads and checks artifact metadata; lazy: it is needed only with a decoder to check against
    from neuroloop_nodes.decoders.registry import read_artifact_meta

    try:
        return read_artifact_meta(decoder_artifact)[1]
    except (FileNotFoundError, ValueError) as exc:
        raise RecordingError(f"parameter 'decoder_artifact': {exc}") from None


def montage_of(decoder_artifact: str) -> FeatureSpec:
    """The feature spec (montage) of the decoder the windows go to; the default without one."""
    if not decoder_artifact:
        return DEFAULT_SPEC
    meta = _artifact_meta(decoder_artifact)
    try:
        spec = FeatureSpec.from_dict(meta["feature_spec"])
    except (KeyError, TypeError, ValueError):
        raise RecordingError(f"parameter 'decoder_artifact': {decoder_artifact} has no readable field "
                             "'feature_spec'") from None
    return DEFAULT_SPEC if spec == DEFAULT_SPEC else spec


def file_schedule(source: str, path: str, participant: str = "", window_stride: int = 1, stream_name: str = "",
                  channel_map: str = "", spec: FeatureSpec = DEFAULT_SPEC, log=lambda text: None,
                  decoder_artifact: str = ""):
    """A replay Schedule of a recording's windows (and its markers, kind "marker") at their recorded times.
    With ``decoder_artifact``, a recording in another unit or scale than the decoder's is refused."""

    if not path:
        raise RecordingError(f"parameter 'recording' is empty (source: {source}): the {source.upper()} file to replay")
    rec = read_recording(source, path, spec, stream_name, channel_map)
    for note in rec.notes:
        log(note)
    if decoder_artifact:
        meta = _artifact_meta(decoder_artifact)
        want = tuple(meta.get("feature_spec", {}).get("channels", ()))
        if want and want != rec.channels and set(want) == set(rec.channels):  # the decoder's order
            order = [rec.channels.index(c) for c in want]
            rec.values, rec.channels = rec.values[:, order], want
        if want and want != rec.channels:
            raise RecordingError(f"{path}: its montage is {list(rec.channels)}, the decoder {decoder_artifact} was "
                                 f"trained on {list(want)}")
        good = rec.values[~rec.bad] if rec.bad is not None else rec.values
        check_scale(str(path), good, rec.channels, rec.unit, meta, decoder_artifact)
    who = participant or Path(path).stem
    ws = recording_windows(rec, window_stride, who, Path(path).name)
    if len(ws) == 0:
        raise RecordingError(f"{path}: no complete window ({rec.spec.window_samples} samples at "
                             f"{rec.spec.sample_rate_hz:g} Hz without a gap over 2 s or a NaN or flat stretch) in "
                             f"{len(rec.times)} samples")
    start = float(ws.end_time[0])
    events = [(float(ws.end_time[i]) - start, 1, "window", from_window_set(ws, i, i, "recording"))
              for i in range(len(ws))]
    events += [(t - start, 2, "marker", label) for t, label in rec.markers if t >= start]
    skipped = sum(1 for t, _ in rec.markers if t < start)
    if skipped:
        log(f"{path}: {skipped} marker(s) before the first complete window are not replayed")
    events.sort(key=lambda e: (e[0], e[1]))
    return Schedule(events, 0, len(ws), f"{rec.summary}; {len(ws)} windows", [ws], [], False)
