"""Recordings from a lab's own files: XDF (Lab Streaming Layer's LabRecorder) and SNIRF.

``read_xdf`` loads the NIRS stream of an XDF file with pyxdf, which aligns every stream's clock
to the recording computer's from the file's clock-offset chunks and, for a stream with a nominal
rate, dejitters its timestamps (``synchronize_clocks`` and ``dejitter_timestamps``, pyxdf's
defaults); channels are matched to the decoder's feature spec by label, and a marker stream's
samples become task events. ``read_snirf`` loads a SNIRF file with MNE-Python's reader. Its
haemoglobin is used as it is, and raw intensity goes through MNE's optical density and
modified Beer-Lambert law (ppf 6, MNE's default; ``mne.preprocessing.nirs``, the functions
MNE-NIRS builds on); the signal is resampled to the decoder's rate with MNE's anti-aliased
resampler where its rate differs. A small YAML file says which SNIRF channel feeds each feature
channel. ``file_schedule`` turns either into the windows the replay node publishes.

Every error names the file (or the YAML file) and what was expected.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from neuroloop_nodes.data.features import DEFAULT_SPEC, FeatureSpec, make_windows
from neuroloop_nodes.sources.base import from_window_set
from neuroloop_nodes.sources.errors import RecordingError  # re-exported: its home before sources/errors.py
from neuroloop_nodes.sources.recorded import Schedule

__all__ = ["Recording", "RecordingError", "read_xdf", "read_snirf", "read_channel_map", "read_recording",
           "file_schedule", "XDF_STREAM_TYPE"]

XDF_STREAM_TYPE = "NIRS"
MARKER_TYPES = ("markers", "marker", "events")


@dataclass
class Recording:
    path: Path
    times: np.ndarray  # (M,) seconds on the recording's clock, increasing
    values: np.ndarray  # (M, C) in the feature spec's channel order
    channels: tuple[str, ...]
    markers: list[tuple[float, str]] = field(default_factory=list)  # task events (time, label)
    summary: str = ""


def _check_channels(path: Path, got: list[str], spec: FeatureSpec, what: str) -> list[int]:
    """Indices of the spec's channels among ``got``; RecordingError names missing and extra ones."""
    missing = [c for c in spec.channels if c not in got]
    extra = [c for c in got if c not in spec.channels]
    dup = sorted({c for c in got if got.count(c) > 1})
    if missing or extra or dup:
        parts = ([f"missing {missing}"] if missing else []) + ([f"extra {extra}"] if extra else []) + \
                ([f"duplicated {dup}"] if dup else [])
        raise RecordingError(f"{path}: {what} has channels {got}; the decoder's feature spec {spec.spec_id} expects "
                             f"exactly {list(spec.channels)} ({'; '.join(parts)})")
    return [got.index(c) for c in spec.channels]


def _increasing(path: Path, times: np.ndarray, values: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
    if len(times) < 2:
        raise RecordingError(f"{path}: {what} holds {len(times)} sample(s); a window needs {DEFAULT_SPEC.window_samples}")
    if not np.all(np.isfinite(values)):
        bad = int(np.argmax(~np.all(np.isfinite(values), axis=1)))
        raise RecordingError(f"{path}: {what} has NaN or inf values (first at sample {bad})")
    if np.any(np.diff(times) <= 0):
        bad = int(np.argmax(np.diff(times) <= 0)) + 1
        raise RecordingError(f"{path}: {what}: timestamps must increase (sample {bad} at {times[bad]:.6f} s is not "
                             f"after {times[bad - 1]:.6f} s)")
    return times, values


# ----------------------------------------------------------------------------------------- XDF
def _xdf_labels(stream: dict) -> list[str]:
    try:
        chans = stream["info"]["desc"][0]["channels"][0]["channel"]
        return [str(c["label"][0]) for c in chans]
    except (KeyError, IndexError, TypeError):
        return []


def check_xdf_chunks(path: Path) -> None:
    """Walk an XDF file's chunk headers (a length of 1, 4 or 8 bytes, then that many bytes) before
    pyxdf reads it: a file cut short (a recorder that died) or a chunk claiming more bytes than the
    file holds is refused here, naming where, instead of replaying part of it without a word or
    failing inside pyxdf with a bare MemoryError."""
    size = path.stat().st_size
    with path.open("rb") as fh:
        if fh.read(4) != b"XDF:":
            raise RecordingError(f"{path}: not a readable XDF file (it does not start with 'XDF:')")
        pos, k = 4, 0
        while pos < size:
            n_bytes = fh.read(1)
            if not n_bytes or n_bytes[0] not in (1, 4, 8):
                raise RecordingError(f"{path}: not a readable XDF file (damaged): chunk {k} at byte {pos:,} has a length field of "
                                     f"{n_bytes[0] if n_bytes else 0} bytes (1, 4 or 8 expected)")
            raw = fh.read(n_bytes[0])
            length = int.from_bytes(raw, "little")
            start = pos + 1 + n_bytes[0]
            if len(raw) < n_bytes[0] or start + length > size:
                raise RecordingError(f"{path}: not a readable XDF file (truncated or damaged): chunk {k} at byte {pos:,} claims "
                                     f"{length:,} bytes, the file holds {max(size - start, 0):,} more (of {size:,}); "
                                     "nothing of it was replayed")
            fh.seek(start + length)
            pos, k = start + length, k + 1


def read_xdf(path: str | Path, spec: FeatureSpec = DEFAULT_SPEC, stream_name: str = "") -> Recording:
    """The NIRS stream (type NIRS, or named ``stream_name``) of an XDF file, and its markers."""
    # pyxdf only for XDF files
    import pyxdf

    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"XDF file not found: {path}")
    check_xdf_chunks(path)
    try:
        streams, _ = pyxdf.load_xdf(str(path), synchronize_clocks=True, dejitter_timestamps=True)
    except Exception as exc:  # noqa: BLE001 - pyxdf raises many kinds on a damaged file
        raise RecordingError(f"{path}: not a readable XDF file ({type(exc).__name__}: {exc})") from None

    def name(s):
        return str(s["info"]["name"][0])

    def kind(s):
        return str(s["info"]["type"][0])

    found = [f"{name(s)} ({kind(s)})" for s in streams]
    nirs = [s for s in streams if (name(s) == stream_name if stream_name else kind(s) == XDF_STREAM_TYPE)]
    if len(nirs) != 1:
        want = f"named {stream_name!r}" if stream_name else f"of type {XDF_STREAM_TYPE!r}"
        hint = (f"; set the parameter 'xdf_stream' to one of {[name(s) for s in nirs]}" if len(nirs) > 1 else
                "; set the parameter 'xdf_stream' to the NIRS stream's name" if found else "")
        raise RecordingError(f"{path}: expected one stream {want}, found {len(nirs)}; streams: {found or 'none'}{hint}")
    s = nirs[0]
    idx = _check_channels(path, _xdf_labels(s), spec, f"stream {name(s)!r}")
    series = np.asarray(s["time_series"], dtype=np.float64)
    times, values = _increasing(path, np.asarray(s["time_stamps"], np.float64), series[:, idx] if series.size else
                                series.reshape(0, len(idx)), f"stream {name(s)!r}")
    markers = []
    for m in streams:
        if kind(m).lower() in MARKER_TYPES or str(m["info"]["channel_format"][0]) == "string":
            if m is s:
                continue
            for t, v in zip(np.asarray(m["time_stamps"], np.float64), m["time_series"]):
                markers.append((float(t), str(v[0] if isinstance(v, (list, tuple, np.ndarray)) else v)))
    markers.sort()
    return Recording(path, times, values, tuple(spec.channels), markers,
                     f"XDF {path.name}: stream {name(s)!r}, {len(times)} samples, {len(markers)} markers")


# ----------------------------------------------------------------------------------------- SNIRF
def read_channel_map(path: str | Path, spec: FeatureSpec = DEFAULT_SPEC) -> dict[str, str]:
    """A YAML mapping ``channels: {feature channel: SNIRF channel name as MNE names it}``,
    e.g. ``L_O_DSI: S1_D1 hbo``; every feature channel exactly once."""

    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"channel map not found: {path} (parameter 'snirf_channel_map')")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise RecordingError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("channels"), dict):
        raise RecordingError(f"{path}: expected a mapping with key 'channels': {{feature channel: SNIRF channel}}, "
                             f"got {type(doc).__name__ if not isinstance(doc, dict) else sorted(doc)}")
    cmap = {str(k): v for k, v in doc["channels"].items()}
    unknown = sorted(set(cmap) - set(spec.channels))
    missing = [c for c in spec.channels if c not in cmap]
    if unknown or missing:
        raise RecordingError(f"{path}: 'channels' must name each feature channel {list(spec.channels)} once"
                             + (f"; unknown {unknown}" if unknown else "") + (f"; missing {missing}" if missing else ""))
    bad = {k: v for k, v in cmap.items() if not isinstance(v, str) or not v.strip()}
    if bad:
        raise RecordingError(f"{path}: 'channels' values must be SNIRF channel names such as 'S1_D1 hbo', got {bad}")
    return {k: cmap[k].strip() for k in spec.channels}


def check_self_contained(path: Path) -> None:
    """Refuse an HDF5 file whose data lives elsewhere: external links, external storage and virtual
    datasets make the reader pull bytes from other files on this machine, which the replay would then
    publish as the recording and the recorder write into a bag."""
    # h5py only for SNIRF files (MNE's reader needs it too)
    import h5py

    try:
        f = h5py.File(path, "r")
    except (OSError, ValueError) as exc:
        raise RecordingError(f"{path}: not a readable SNIRF file (HDF5: {exc})") from None
    bad: list[str] = []
    with f:
        def dataset(name, obj):
            if isinstance(obj, h5py.Dataset):
                if obj.external:
                    bad.append(f"/{name} keeps its data in {obj.external[0][0]!r} (external storage)")
                if obj.is_virtual:
                    bad.append(f"/{name} is a virtual dataset (its data lives in other files)")

        try:  # a damaged file fails as the walk reaches the damage, with HDF5's own exception kinds
            f.visititems_links(lambda name, link: bad.append(f"/{name} is an external link to {link.filename}")
                               if isinstance(link, h5py.ExternalLink) else None)
            f.visititems(dataset)
        except Exception as exc:  # noqa: BLE001 - OSError, RuntimeError, UnicodeDecodeError, SystemError seen
            raise RecordingError(f"{path}: not a readable SNIRF file (HDF5: {type(exc).__name__}: {exc})") from None
    if bad:
        raise RecordingError(f"{path}: refused, a SNIRF file must hold its own data: " + "; ".join(bad[:5])
                             + (f" (and {len(bad) - 5} more)" if len(bad) > 5 else ""))


def read_snirf(path: str | Path, channel_map: str | Path, spec: FeatureSpec = DEFAULT_SPEC) -> Recording:
    """HbO/HbR of a SNIRF file at the decoder's rate, in the feature spec's channel order."""
    # MNE only for SNIRF files
    import mne

    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"SNIRF file not found: {path}")
    check_self_contained(path)
    cmap = read_channel_map(channel_map, spec)
    try:
        raw = mne.io.read_raw_snirf(str(path), preload=True, verbose="error")
    except Exception as exc:  # noqa: BLE001 - h5py / MNE raise many kinds on a damaged file
        raise RecordingError(f"{path}: not a readable SNIRF file ({type(exc).__name__}: {exc})") from None
    types = set(raw.get_channel_types())
    how = "haemoglobin as recorded"
    if "fnirs_cw_amplitude" in types:
        raw = mne.preprocessing.nirs.beer_lambert_law(mne.preprocessing.nirs.optical_density(raw, verbose="error"),
                                                      ppf=6.0)
        how = "raw intensity -> optical density -> haemoglobin (MNE, ppf 6)"
    elif "fnirs_od" in types:
        raw = mne.preprocessing.nirs.beer_lambert_law(raw, ppf=6.0)
        how = "optical density -> haemoglobin (MNE, ppf 6)"
    elif not types & {"hbo", "hbr"}:
        raise RecordingError(f"{path}: holds channel types {sorted(types)}; expected hbo/hbr, fnirs_od or "
                             "fnirs_cw_amplitude")
    names = list(raw.ch_names)
    absent = {k: v for k, v in cmap.items() if v not in names}
    if absent:
        raise RecordingError(f"{path}: the channel map {channel_map} names channels the file does not have: {absent}; "
                             f"the file has {names}")
    rate = float(raw.info["sfreq"])
    if abs(rate - spec.sample_rate_hz) > 1e-6 * spec.sample_rate_hz:
        raw = raw.copy().resample(spec.sample_rate_hz, verbose="error")
        how += f", resampled {rate:g} -> {spec.sample_rate_hz:g} Hz"
    data = raw.get_data(picks=[cmap[c] for c in spec.channels]).T
    # at exactly the decoder's rate now: sample k at first_time + k / rate (MNE's sfreq, estimated from the
    # file's time vector, may differ in the last digits)
    times = float(raw.first_time) + np.arange(len(data)) / spec.sample_rate_hz
    times, data = _increasing(path, np.asarray(times, np.float64), data, "the recording")
    markers = [(float(o), str(d)) for o, d in zip(raw.annotations.onset, raw.annotations.description)]
    return Recording(path, times, data, tuple(spec.channels), markers,
                     f"SNIRF {path.name}: {len(times)} samples at {spec.sample_rate_hz:g} Hz ({how}), "
                     f"{len(markers)} annotations")


def read_recording(source: str, path: str, spec: FeatureSpec = DEFAULT_SPEC, stream_name: str = "",
                   channel_map: str = "") -> Recording:
    if source == "xdf":
        return read_xdf(path, spec, stream_name)
    if source == "snirf":
        if not channel_map:
            raise RecordingError("parameter 'snirf_channel_map' is empty: source snirf needs the YAML file that maps "
                                 "each feature channel to a SNIRF channel")
        return read_snirf(path, channel_map, spec)
    raise RecordingError(f"unknown recording source {source!r}; expected xdf or snirf")


def file_schedule(source: str, path: str, participant: str = "", window_stride: int = 1, stream_name: str = "",
                  channel_map: str = "", spec: FeatureSpec = DEFAULT_SPEC, log=lambda text: None):
    """A replay Schedule of a recording's windows (and its markers, kind "marker") at their recorded times."""

    if not path:
        raise RecordingError(f"parameter 'recording' is empty (source: {source}): the {source.upper()} file to replay")
    rec = read_recording(source, path, spec, stream_name, channel_map)
    who = participant or Path(path).stem
    ws = make_windows(rec.times, rec.values, spec, stride=window_stride, participant=who, session=Path(path).name)
    if len(ws) == 0:
        raise RecordingError(f"{path}: no complete window ({spec.window_samples} samples at {spec.sample_rate_hz:g} Hz "
                             f"without a gap over 2 s) in {len(rec.times)} samples")
    start = float(ws.end_time[0])
    events = [(float(ws.end_time[i]) - start, 1, "window", from_window_set(ws, i, i, "recording"))
              for i in range(len(ws))]
    events += [(t - start, 2, "marker", label) for t, label in rec.markers if t >= start]
    skipped = sum(1 for t, _ in rec.markers if t < start)
    if skipped:
        log(f"{path}: {skipped} marker(s) before the first complete window are not replayed")
    events.sort(key=lambda e: (e[0], e[1]))
    return Schedule(events, 0, len(ws), f"{rec.summary}; {len(ws)} windows", [ws], [], False)
