"""What a recording holds, before anyone maps or replays it:

    ./nl inspect FILE.snirf | FILE.xdf | DATASET_DIR [--map-template MAP.yaml]

streams, channels (kind, wavelength, position), sampling rate, unit, markers, duration, gaps and
NaN or flat stretches. ``--map-template`` writes a channel map (data/montage.py) naming every
haemoglobin channel (SNIRF: after conversion, as the replay reads it) or every stream channel
(XDF), with the hemisphere read from the channel's position: the x coordinate of the midpoint
between source and detector as the file stores it, negative = left (L), positive = right (R),
within 5 mm of 0 = midline (M); unknown (``X``) where the file has no positions.
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

import numpy as np
import yaml

from neuroloop_nodes.data.errors import DataFormatError, RecordingError
from neuroloop_nodes.data.quality import describe, find_bad_stretches
from neuroloop_nodes.data.recordings import (XDF_STREAM_TYPE, check_self_contained, check_snirf_fields, check_xdf_chunks,
                                             xdf_channels)

__all__ = ["inspect_snirf", "inspect_xdf", "main"]

MIDLINE_M = 0.005


def _hemisphere(x: float | None) -> str:
    if x is None or not np.isfinite(x):
        return "X"
    return "M" if abs(x) <= MIDLINE_M else ("L" if x < 0 else "R")


def _gaps(times: np.ndarray, max_gap_s: float = 2.0) -> list[tuple[float, float]]:
    d = np.diff(times)
    return [(float(times[i]), float(d[i])) for i in np.flatnonzero(d > max_gap_s)]


def inspect_snirf(path: Path, out=print) -> dict:
    """Report a SNIRF file; returns the channel-map template's channels."""
    # MNE and the readers' field checks only for SNIRF files
    import mne

    check_self_contained(path)
    check_snirf_fields(path)
    try:
        raw = mne.io.read_raw_snirf(str(path), preload=True, verbose="error")
    except Exception as exc:  # noqa: BLE001 - h5py / MNE raise many kinds on a damaged file
        raise RecordingError(f"{path}: not a readable SNIRF file ({type(exc).__name__}: {exc})") from None
    types = raw.get_channel_types()
    unit = {"hbo": "mol/L (haemoglobin; replayed in uM)", "hbr": "mol/L (haemoglobin; replayed in uM)",
            "fnirs_od": "optical density", "fnirs_cw_amplitude": "raw intensity (a.u.)"}
    subject = (raw.info.get("subject_info") or {}).get("his_id", "")
    out(f"{path}: SNIRF, {len(raw.ch_names)} channels, {raw.info['sfreq']:g} Hz, {raw.n_times} samples "
        f"({raw.times[-1]:.1f} s){f', subject {subject}' if subject else ''}")
    out(f"  unit: {', '.join(sorted({unit.get(t, t) for t in types}))}")
    rows, template = [], {}
    for i, (name, kind) in enumerate(zip(raw.ch_names, types)):
        loc = raw.info["chs"][i]["loc"]
        mid = loc[:3] if np.isfinite(loc[:3]).all() and np.any(loc[:3]) else None
        wl = float(loc[9]) if kind in ("fnirs_od", "fnirs_cw_amplitude") and np.isfinite(loc[9]) and loc[9] > 0 else None
        hemi = _hemisphere(None if mid is None else float(mid[0]))
        dist = float(np.linalg.norm(loc[3:6] - loc[6:9])) if np.isfinite(loc[3:9]).all() and np.any(loc[3:9]) else None
        rows.append(f"  {name:<14}{kind:<20}{f'{wl:g} nm' if wl else '-':>9}  hemisphere {hemi}"
                    + (f"  midpoint ({mid[0]:+.3f}, {mid[1]:+.3f}, {mid[2]:+.3f}) m" if mid is not None else "")
                    + (f"  source-detector {dist * 100:.1f} cm" if dist else ""))
        pair = name.split(" ")[0]
        for hb in (("hbo", "hbr") if kind not in ("hbo", "hbr") else (kind,)):
            template.setdefault(f"{hemi}_{pair}_{hb}", f"{pair} {hb}")
    out("  channels:")
    for r in rows:
        out(r)
    counts: dict[str, int] = {}
    for d in raw.annotations.description:
        counts[str(d)] = counts.get(str(d), 0) + 1
    out(f"  markers (stim): {len(raw.annotations)}" + (f": {', '.join(f'{k} x{v}' for k, v in counts.items())}" if counts else ""))
    times = float(raw.first_time) + raw.times
    _, stretches = find_bad_stretches(times, raw.get_data().T, raw.ch_names)
    out(f"  NaN or flat stretches: {describe(stretches, float(times[0])) if stretches else 'none'}")
    return template


def inspect_xdf(path: Path, out=print) -> dict:
    """Report an XDF file's streams; returns the channel-map template of its NIRS stream."""
    # pyxdf and the readers only for XDF files
    import pyxdf

    complete, cut = check_xdf_chunks(path)
    try:
        streams, _ = pyxdf.load_xdf(io.BytesIO(path.read_bytes()[:complete]) if cut else str(path),
                                    synchronize_clocks=True, dejitter_timestamps=True)
    except Exception as exc:  # noqa: BLE001 - pyxdf raises many kinds on a damaged file
        raise RecordingError(f"{path}: not a readable XDF file ({type(exc).__name__}: {exc})") from None
    out(f"{path}: XDF, {len(streams)} stream(s)" + (f"; {cut}" if cut else ""))
    template = {}
    for s in streams:
        info = s["info"]
        name, kind = str(info["name"][0]), str(info["type"][0])
        ts = np.asarray(s["time_stamps"], np.float64)
        labels, units = xdf_channels(s)
        n = int(info["channel_count"][0])
        dur = f"{ts[-1] - ts[0]:.1f} s" if len(ts) > 1 else "-"
        out(f"  stream {name!r} type {kind}: {n} channels, nominal {info['nominal_srate'][0]} Hz, {len(ts)} samples, {dur}")
        if str(info["channel_format"][0]) == "string":
            vals = [str(v[0] if isinstance(v, (list, tuple, np.ndarray)) else v) for v in s["time_series"]]
            kinds = sorted(set(vals))
            out(f"    markers: {len(vals)}" + (f" ({', '.join(kinds[:10])}{' ...' if len(kinds) > 10 else ''})" if kinds else ""))
            continue
        out(f"    channels: {labels if labels else '(no labels: map them by index 0-' + str(n - 1) + ')'}")
        if any(units):
            out(f"    units: {sorted(set(u for u in units if u))}")
        gaps = _gaps(ts)
        out(f"    gaps over 2 s: {len(gaps)}" + (f" (first at {gaps[0][0] - ts[0]:.1f} s, {gaps[0][1]:.1f} s long)" if gaps else ""))
        x = np.asarray(s["time_series"], np.float64)
        if x.size:
            _, stretches = find_bad_stretches(ts, x, labels or [f"#{i}" for i in range(n)])
            out(f"    NaN or flat stretches: {describe(stretches, float(ts[0])) if stretches else 'none'}")
        if kind == XDF_STREAM_TYPE and not template:
            template = {(lab or f"ch{i}"): (lab or i) for i, lab in enumerate(labels or [""] * n)}
    return template


def _dataset(path: Path, out=print) -> None:
    # the fNIRS2RL loader (pandas) only for a dataset directory
    from neuroloop_nodes.data.loader import load_dataset

    for task in ("passive", "active"):
        ds = load_dataset(path, task)
        out(ds.report())


def write_template(path: Path, channels: dict, source: Path) -> None:
    head = (f"# A channel map for {source.name} (./nl inspect --map-template): feature channel -> the recording's "
            "channel.\n# Keep the channels the decoder should see, rename them freely (the names are the montage), "
            "and give\n# the same map to ./nl decoders train --recordings and to fnirs_replay (-p channel_map:=...).\n"
            "# Names start with the hemisphere read from the positions: L, R, M (midline), X (no positions).\n")
    path.write_text(head + yaml.safe_dump({"montage": source.stem, "channels": channels}, sort_keys=False))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="nl inspect", description=__doc__.split("\n")[0])
    p.add_argument("path", help="a .snirf or .xdf file, or a dataset directory (fNIRS2RL layout)")
    p.add_argument("--map-template", metavar="MAP.yaml", help="write a channel map of every channel here")
    a = p.parse_args(argv)
    path = Path(a.path)
    try:
        if path.is_dir():
            if a.map_template:
                print("error: --map-template is for a .snirf or .xdf file (a dataset's channels are fNIRS2RL's)",
                      file=sys.stderr)
                return 2
            _dataset(path)
            return 0
        if not path.is_file():
            print(f"error: {path}: no such file or directory", file=sys.stderr)
            return 2
        suffix = path.suffix.lower()
        if suffix not in (".snirf", ".xdf"):
            print(f"error: {path}: expected a .snirf or .xdf file or a dataset directory", file=sys.stderr)
            return 2
        template = inspect_snirf(path) if suffix == ".snirf" else inspect_xdf(path)
    except (RecordingError, DataFormatError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("stopped (Ctrl-C)", file=sys.stderr)
        return 130
    if a.map_template:
        if not template:
            print(f"error: {path}: no NIRS channels to map", file=sys.stderr)
            return 2
        write_template(Path(a.map_template), template, path)
        print(f"wrote a channel map of {len(template)} channels to {a.map_template}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
