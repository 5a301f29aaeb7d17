"""Recordings from a lab's own files: XDF (Lab Streaming Layer's LabRecorder) and SNIRF.

``read_xdf`` loads the NIRS stream of an XDF file with pyxdf, which aligns every stream's clock
to the recording computer's from the file's clock-offset chunks and, for a stream with a nominal
rate, dejitters its timestamps (``synchronize_clocks`` and ``dejitter_timestamps``, pyxdf's
defaults); channels are matched to the decoder's feature channels by label (or through a channel
map, data/montage.py), and a marker stream's samples become task events. ``read_snirf`` loads
a SNIRF file with MNE-Python's reader after checking its fields with h5py (so a malformed file is
named field by field, not by MNE's internals). Its haemoglobin is used as it is, and raw intensity
goes through MNE's optical density and modified Beer-Lambert law (ppf 6, MNE's default;
``mne.preprocessing.nirs``, the functions MNE-NIRS builds on); haemoglobin is replayed in uM; the
signal is resampled to the decoder's rate with MNE's anti-aliased resampler where its rate
differs. A channel map says which recording channel feeds each feature channel, and its names are
the montage. ``recording_windows`` cuts its windows; the replay node publishes them
(sources/files.py) and ``./nl decoders train --recordings`` trains on them (decoders/recording_sessions.py).

Real recordings are imperfect: NaN and flat stretches become gaps (data/quality.py) that no
window spans, named per channel; an XDF file cut short replays the chunks it holds and says what
is missing. Every error names the file (or the YAML file), the field and what was expected.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from neuroloop_nodes.data.features import DEFAULT_SPEC, FeatureSpec, WindowSet, empty_windows, make_windows
from neuroloop_nodes.data.errors import RecordingError
from neuroloop_nodes.data.montage import HB_UNIT, UNIT_FACTORS, ChannelMap, read_channel_map
from neuroloop_nodes.data.quality import BadStretch, describe, find_bad_stretches, good_segments

__all__ = ["Recording", "RecordingError", "read_xdf", "read_snirf", "read_channel_map", "read_recording",
           "recording_windows", "XDF_STREAM_TYPE"]

XDF_STREAM_TYPE = "NIRS"
MARKER_TYPES = ("markers", "marker", "events")


@dataclass
class Recording:
    path: Path
    times: np.ndarray  # (M,) seconds on the recording's clock, increasing
    values: np.ndarray  # (M, C) in the feature spec's channel order; NaN where a sample is bad
    channels: tuple[str, ...]
    markers: list[tuple[float, str]] = field(default_factory=list)  # task events (time, label)
    summary: str = ""
    unit: str = ""  # what ``values`` are in: "uM" (haemoglobin), an XDF stream's own unit, "" = not recorded
    bad: np.ndarray | None = None  # (M,) bool: inside some channel's NaN or flat stretch (a gap)
    stretches: list[BadStretch] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # what the replay should say (a truncated file, gaps)

    @property
    def spec(self) -> FeatureSpec:
        return DEFAULT_SPEC if self.channels == DEFAULT_SPEC.channels else FeatureSpec(channels=self.channels)


def _check_channels(path: Path, got: list[str], spec: FeatureSpec, what: str) -> list[int]:
    """Indices of the spec's channels among ``got``; RecordingError names missing and extra ones."""
    if not got:
        raise RecordingError(f"{path}: {what} has no channel labels (desc/channels/channel/label); give a channel map "
                             f"(parameter 'channel_map') whose values are the stream's channel indices, 0-based")
    missing = [c for c in spec.channels if c not in got]
    extra = [c for c in got if c not in spec.channels]
    dup = sorted({c for c in got if got.count(c) > 1})
    if missing or extra or dup:
        parts = ([f"missing {missing}"] if missing else []) + ([f"extra {extra}"] if extra else []) + \
                ([f"duplicated {dup}"] if dup else [])
        raise RecordingError(f"{path}: {what} has channels {got}; the decoder's feature spec {spec.spec_id} expects "
                             f"exactly {list(spec.channels)} ({'; '.join(parts)}); or give a channel map "
                             "(parameter 'channel_map')")
    return [got.index(c) for c in spec.channels]


def _mapped(path: Path, got: list[str], n: int, cmap: ChannelMap, what: str) -> list[int]:
    """Indices of the channel map's recording channels among ``got`` (labels) or ``range(n)``."""
    idx, absent = [], {}
    for feat, src in cmap.channels.items():
        if isinstance(src, int):
            if src >= n:
                absent[feat] = src
            idx.append(src)
        elif src in got:
            if got.count(src) > 1:
                raise RecordingError(f"{path}: {what} has two channels labelled {src!r}; name it by index in the "
                                     f"channel map {cmap.path}")
            idx.append(got.index(src))
        else:
            absent[feat] = src
    if absent:
        raise RecordingError(f"{path}: the channel map {cmap.path} names channels {what} does not have: {absent}; "
                             f"it has {got if got else f'{n} unlabelled channels (indices 0-{n - 1})'}")
    return idx


def _checked(path: Path, times: np.ndarray, values: np.ndarray, channels, what: str, unit: str, markers,
             summary: str, notes: list[str] | None = None, bad_native: list[BadStretch] | None = None,
             bad_mask: np.ndarray | None = None) -> Recording:
    """A Recording of increasing times, its NaN and flat stretches found (gaps, not errors)."""
    if len(times) < 2:
        raise RecordingError(f"{path}: {what} holds {len(times)} sample(s); a window needs {DEFAULT_SPEC.window_samples}")
    if np.any(np.diff(times) <= 0):
        bad = int(np.argmax(np.diff(times) <= 0)) + 1
        raise RecordingError(f"{path}: {what}: timestamps must increase (sample {bad} at {times[bad]:.6f} s is not "
                             f"after {times[bad - 1]:.6f} s)")
    bad, stretches = find_bad_stretches(times, values, channels)
    if bad_mask is not None:  # found before resampling or conversion (SNIRF): named by the file's channels
        bad |= bad_mask
        stretches = sorted(stretches + list(bad_native or []), key=lambda s: (s.start_s, s.channel))
    notes = list(notes or [])
    if stretches:
        notes.append(f"{path}: {len(stretches)} bad stretch(es) become gaps, no window spans one ({int(bad.sum())} of "
                     f"{len(times)} samples): " + describe(stretches, float(times[0])))
    if bad.all():
        raise RecordingError(f"{path}: every sample of {what} is NaN, inf or flat: " + describe(stretches, float(times[0])))
    return Recording(path, times, values, tuple(channels), markers, summary, unit, bad, stretches, notes)


# ----------------------------------------------------------------------------------------- XDF
def xdf_channels(stream: dict) -> tuple[list[str], list[str]]:
    """(labels, units) of an XDF stream's channels, as its header describes them ([] where it does not)."""
    try:
        chans = stream["info"]["desc"][0]["channels"][0]["channel"]
    except (KeyError, IndexError, TypeError):
        return [], []

    def field_of(c, key):
        try:
            return str(c[key][0])
        except (KeyError, IndexError, TypeError):
            return ""

    return [field_of(c, "label") for c in chans], [field_of(c, "unit") for c in chans]


def check_xdf_chunks(path: Path) -> tuple[int, str]:
    """Walk an XDF file's chunk headers (a length of 1, 4 or 8 bytes, then that many bytes) before
    pyxdf reads it. A damaged length field is refused here, naming where; a file cut short inside
    its last chunk (a recorder that died) gives ``(bytes of the complete chunks, what is missing)``
    so that what it holds can be replayed, and a chunk claiming more than the file holds no longer
    reaches pyxdf (a bare MemoryError there)."""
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
                if k < 2:  # the file header, or the first stream's header: nothing to replay
                    raise RecordingError(f"{path}: not a readable XDF file (truncated or damaged): chunk {k} at byte {pos:,} "
                                         f"claims {length:,} bytes, the file holds {max(size - start, 0):,} more (of "
                                         f"{size:,}); nothing of it was replayed")
                return pos, (f"{path}: the file is cut short: chunk {k} at byte {pos:,} claims {length:,} bytes, "
                             f"{max(size - start, 0):,} of them are there (file {size:,} bytes); the samples after byte "
                             f"{pos:,} and the stream footers (the recorded sample counts) are missing, so how many "
                             "samples are lost is not known; replaying what the complete chunks hold")
            fh.seek(start + length)
            pos, k = start + length, k + 1
    return size, ""


def read_xdf(path: str | Path, spec: FeatureSpec = DEFAULT_SPEC, stream_name: str = "",
             channel_map: ChannelMap | None = None) -> Recording:
    """The NIRS stream (type NIRS, or named ``stream_name``) of an XDF file, and its markers. Channels by
    label (the spec's names), or through ``channel_map`` (labels or indices; its names are the montage)."""
    # pyxdf only for XDF files
    import pyxdf

    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"XDF file not found: {path}")
    complete, cut = check_xdf_chunks(path)
    try:
        src = io.BytesIO(path.read_bytes()[:complete]) if cut else str(path)
        streams, _ = pyxdf.load_xdf(src, synchronize_clocks=True, dejitter_timestamps=True)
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
    labels, units = xdf_channels(s)
    series = np.asarray(s["time_series"], dtype=np.float64)
    n_ch = int(s["info"]["channel_count"][0]) if series.size == 0 else series.shape[1]
    what = f"stream {name(s)!r}"
    if channel_map is not None:
        idx, channels = _mapped(path, labels, n_ch, channel_map, what), tuple(channel_map.channels)
    else:
        idx, channels = _check_channels(path, labels, spec, what), tuple(spec.channels)
    values = series[:, idx] if series.size else series.reshape(0, len(idx))
    picked = {units[i] for i in idx} if units else set()
    unit = picked.pop() if len(picked) == 1 else ""
    if unit in UNIT_FACTORS:  # haemoglobin with a unit: replayed in uM, as SNIRF's
        values, unit = values * UNIT_FACTORS[unit], HB_UNIT
    markers = []
    for m in streams:
        if kind(m).lower() in MARKER_TYPES or str(m["info"]["channel_format"][0]) == "string":
            if m is s:
                continue
            for t, v in zip(np.asarray(m["time_stamps"], np.float64), m["time_series"]):
                markers.append((float(t), str(v[0] if isinstance(v, (list, tuple, np.ndarray)) else v)))
    markers.sort()
    times = np.asarray(s["time_stamps"], np.float64)
    return _checked(path, times, values, channels, what, unit, markers,
                    f"XDF {path.name}: stream {name(s)!r}, {len(times)} samples, {len(markers)} markers"
                    + (" (file cut short)" if cut else ""), notes=[cut] if cut else [])


# ----------------------------------------------------------------------------------------- SNIRF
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


def check_snirf_fields(path: Path) -> str:
    """The fields MNE's reader needs, checked first so that a malformed file is named by its field
    and what was expected (MNE would fail with ``len() of unsized object`` or an AssertionError).
    Returns the data group's name."""
    # h5py only for SNIRF files
    import h5py

    def fail(field_name: str, what: str):
        raise RecordingError(f"{path}: SNIRF field {field_name} {what}")

    try:
        with h5py.File(path, "r") as f:
            nirs = next((k for k in ("nirs", "nirs1") if isinstance(f.get(k), h5py.Group)), None)
            if nirs is None:
                fail("/nirs", f"is missing (the file's top level holds {sorted(f.keys())})")
            g = f[nirs]
            data = next((k for k in sorted(g.keys()) if k.startswith("data") and isinstance(g[k], h5py.Group)), None)
            if data is None:
                fail(f"/{nirs}/data1", "is missing (no measurement data)")
            d = g[data]
            where = f"/{nirs}/{data}"
            for key in ("time", "dataTimeSeries"):
                if not isinstance(d.get(key), h5py.Dataset):
                    fail(f"{where}/{key}", "is missing")
            series, time = d["dataTimeSeries"], d["time"]
            if series.ndim != 2:
                fail(f"{where}/dataTimeSeries", f"must be 2-D (samples x channels), has shape {series.shape}")
            if time.ndim != 1 or time.shape[0] < 2:
                fail(f"{where}/time", f"must be a 1-D vector of sample times (or [start, step]), has shape {time.shape}")
            rows, cols = series.shape
            t = np.asarray(time[()], np.float64)
            if len(t) != rows and not (len(t) == 2 and rows != 2):
                if len(t) == cols:
                    fail(f"{where}/dataTimeSeries", f"looks transposed: shape {series.shape} (channels x samples?), its "
                         f"time vector has {len(t)} entries; SNIRF stores samples x channels")
                fail(f"{where}/time", f"has {len(t)} entries, {where}/dataTimeSeries has {rows} samples: they must "
                     "be equal (or time is [start, step])")
            if len(t) == rows:
                if not np.all(np.isfinite(t)):
                    fail(f"{where}/time", f"has NaN or inf entries (first at sample {int(np.argmax(~np.isfinite(t)))})")
                step = np.diff(t)
                if np.any(step <= 0):
                    i = int(np.argmax(step <= 0)) + 1
                    fail(f"{where}/time", f"must increase: sample {i} at {t[i]:.6f} s is not after sample {i - 1} at "
                         f"{t[i - 1]:.6f} s (a duplicated or reordered timestamp)")
            elif not (np.isfinite(t).all() and t[1] > 0):
                fail(f"{where}/time", f"as [start, step] needs a positive step, got {t.tolist()}")
            lists = [k for k in d.keys() if k.startswith("measurementList")]
            n_lists = (len(d["measurementLists"]["sourceIndex"]) if "measurementLists" in d and
                       "sourceIndex" in d["measurementLists"] else len(lists))
            if n_lists != cols:
                fail(f"{where}/measurementList", f"describes {n_lists} channels, dataTimeSeries has {cols} columns")
            wl = g.get("probe/wavelengths")
            if not isinstance(wl, h5py.Dataset) or wl.ndim != 1 or wl.shape[0] == 0:
                fail(f"/{nirs}/probe/wavelengths", "is missing or empty (the probe's wavelengths in nm: a 1-D vector)"
                     if not isinstance(wl, h5py.Dataset) else f"must be a non-empty 1-D vector, has shape {wl.shape}")
            return data
    except RecordingError:
        raise
    except Exception as exc:  # noqa: BLE001 - h5py on a damaged file
        raise RecordingError(f"{path}: not a readable SNIRF file (HDF5: {type(exc).__name__}: {exc})") from None


def _pair(ch: str) -> str:
    return ch.split(" ")[0]


def read_snirf(path: str | Path, channel_map: str | Path | ChannelMap, spec: FeatureSpec | None = None) -> Recording:
    """HbO/HbR (uM) of a SNIRF file at the decoder's rate, in the channel map's order. With ``spec``, the map
    must name exactly its channels."""
    # MNE only for SNIRF files
    import mne

    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"SNIRF file not found: {path}")
    check_self_contained(path)
    check_snirf_fields(path)
    cmap = channel_map if isinstance(channel_map, ChannelMap) else read_channel_map(channel_map, spec)
    spec = cmap.spec
    try:
        raw = mne.io.read_raw_snirf(str(path), preload=True, verbose="error")
    except Exception as exc:  # noqa: BLE001 - h5py / MNE raise many kinds on a damaged file
        raise RecordingError(f"{path}: not a readable SNIRF file ({type(exc).__name__}: {exc})") from None
    types = set(raw.get_channel_types())
    if not types & {"hbo", "hbr", "fnirs_od", "fnirs_cw_amplitude"}:
        raise RecordingError(f"{path}: holds channel types {sorted(types)}; expected hbo/hbr, fnirs_od or "
                             "fnirs_cw_amplitude")
    # bad stretches on the file's own channels and samples, before conversion and resampling smear them
    wanted = {_pair(v) for v in cmap.channels.values() if isinstance(v, str)}
    native = [i for i, c in enumerate(raw.ch_names) if _pair(c) in wanted]
    t_native = float(raw.first_time) + raw.times
    bad_native, native_stretches = find_bad_stretches(t_native, raw.get_data(picks=native).T,
                                                      [raw.ch_names[i] for i in native])
    if bad_native.any():  # filled so the conversion and the resampler stay finite; the span stays a gap
        def fill(x):
            ok = np.isfinite(x)
            return np.interp(np.arange(len(x)), np.flatnonzero(ok), x[ok]) if ok.any() else np.zeros_like(x)

        raw.apply_function(fill, picks=native, channel_wise=True, verbose="error")
    how = "haemoglobin as recorded"
    if "fnirs_cw_amplitude" in types:
        raw = mne.preprocessing.nirs.beer_lambert_law(mne.preprocessing.nirs.optical_density(raw, verbose="error"),
                                                      ppf=6.0)
        how = "raw intensity -> optical density -> haemoglobin (MNE, ppf 6)"
    elif "fnirs_od" in types:
        raw = mne.preprocessing.nirs.beer_lambert_law(raw, ppf=6.0)
        how = "optical density -> haemoglobin (MNE, ppf 6)"
    names = list(raw.ch_names)
    absent = {k: v for k, v in cmap.channels.items() if not isinstance(v, str) or v not in names}
    if absent:
        raise RecordingError(f"{path}: the channel map {cmap.path} names channels the file does not have: {absent}; "
                             f"the file has {names}")
    rate = float(raw.info["sfreq"])
    if abs(rate - spec.sample_rate_hz) > 1e-6 * spec.sample_rate_hz:
        raw = raw.copy().resample(spec.sample_rate_hz, verbose="error")
        how += f", resampled {rate:g} -> {spec.sample_rate_hz:g} Hz"
    data = raw.get_data(picks=[cmap.channels[c] for c in spec.channels]).T * UNIT_FACTORS["M"]  # MNE: mol/L
    # at exactly the decoder's rate now: sample k at first_time + k / rate (MNE's sfreq, estimated from the
    # file's time vector, may differ in the last digits)
    times = float(raw.first_time) + np.arange(len(data)) / spec.sample_rate_hz
    bad = np.zeros(len(times), bool)
    margin = 1.0 / rate + 2.0 / spec.sample_rate_hz  # the resampler's reach around a bad native sample
    for s in native_stretches:
        bad |= (times >= s.start_s - margin) & (times <= s.end_s + margin)
    markers = [(float(o), str(d)) for o, d in zip(raw.annotations.onset, raw.annotations.description)]
    return _checked(path, np.asarray(times, np.float64), data, spec.channels, "the recording", HB_UNIT, markers,
                    f"SNIRF {path.name}: {len(times)} samples at {spec.sample_rate_hz:g} Hz ({how}; in {HB_UNIT}), "
                    f"{len(markers)} annotations", bad_native=native_stretches, bad_mask=bad)


def read_recording(source: str, path: str, spec: FeatureSpec = DEFAULT_SPEC, stream_name: str = "",
                   channel_map: str = "") -> Recording:
    if source == "xdf":
        return read_xdf(path, spec, stream_name, read_channel_map(channel_map) if channel_map else None)
    if source == "snirf":
        if not channel_map:
            p = Path(path)
            if not p.is_file():
                raise RecordingError(f"SNIRF file not found: {p}")
            check_self_contained(p)
            check_snirf_fields(p)
            raise RecordingError(f"{p}: parameter 'channel_map' is empty: a SNIRF recording needs the YAML file that "
                                 "maps each feature channel to one of its channels (./nl inspect FILE --map-template "
                                 "MAP.yaml writes one)")
        return read_snirf(path, channel_map)
    raise RecordingError(f"unknown recording source {source!r}; expected xdf or snirf")


def recording_windows(rec: Recording, stride: int = 1, participant: str = "", session: str = "") -> WindowSet:
    """The recording's windows, cut from each run of good samples alone (no window spans a gap)."""
    spec = rec.spec
    bad = rec.bad if rec.bad is not None else np.zeros(len(rec.times), bool)
    parts = [make_windows(t, v, spec, stride=stride, participant=participant, session=session)
             for t, v in good_segments(rec.times, rec.values, bad)]
    return WindowSet.concat(parts, spec) if parts else empty_windows(spec)


