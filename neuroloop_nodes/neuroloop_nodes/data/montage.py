"""A montage: which channels of a lab's recording feed the decoder, under which names, in which unit.

A channel map (YAML) names the decoder's feature channels (in the file's order) and, for each, the recording's
channel that feeds it: for SNIRF the name MNE-Python gives it after conversion to haemoglobin
(``S1_D1 hbo``), for XDF the stream's channel label or its 0-based index. The map's channel
names are the montage: the feature spec is ``FeatureSpec(channels=<those names>)``, so the
fNIRS2RL device's eight channels (``L_O_DSI`` ... ``R_D_DSphi``) are one montage among others
and a map that names them gives exactly the default spec (existing artifacts keep loading).

Units: haemoglobin is replayed in micromolar (``uM``; MNE reads SNIRF haemoglobin in mol/L, about
1e-6, so it is multiplied by 1e6), the scale decoders trained on a lab's own recordings see. A
decoder artifact records the unit and the per-channel scale of what it was trained on
(``input_unit``, ``input_scale``); ``check_scale`` refuses a recording whose channels sit 100x
or more off that scale, naming the channel, the unit found and the unit expected.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from neuroloop_nodes.data.features import CHANNELS, DEFAULT_SPEC, FeatureSpec
from neuroloop_nodes.data.errors import RecordingError

__all__ = ["ChannelMap", "read_channel_map", "check_scale", "signal_scale", "FNIRS2RL_UNIT", "HB_UNIT",
           "SCALE_TOLERANCE", "UNIT_FACTORS"]

FNIRS2RL_UNIT = "fnirs2rl"  # the fNIRS2RL device's dual-slope intensity and phase, as its CSVs hold them
HB_UNIT = "uM"  # haemoglobin as replayed and trained on
UNIT_FACTORS = {"M": 1e6, "mM": 1e3, "uM": 1.0, "µM": 1.0, "umol/L": 1.0, "mol/L": 1e6, "nM": 1e-3}  # -> uM
SCALE_TOLERANCE = 100.0  # a channel's median |x| this many times off the trained one is another unit


@dataclass(frozen=True)
class ChannelMap:
    """Feature channel -> the recording's channel (a name, or an XDF channel index)."""

    path: Path
    channels: dict  # feature channel name -> str (a channel name) or int (an XDF channel index)
    montage: str = ""

    @property
    def spec(self) -> FeatureSpec:
        names = tuple(self.channels)
        return DEFAULT_SPEC if names == CHANNELS else FeatureSpec(channels=names)


def read_channel_map(path: str | Path, spec: FeatureSpec | None = None) -> ChannelMap:
    """A YAML mapping ``channels: {feature channel: recording channel}`` (optional ``montage: NAME``).
    With ``spec``, the map must name exactly its channels (a decoder's montage)."""
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"channel map not found: {path} (parameter 'channel_map')")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise RecordingError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("channels"), dict) or not doc["channels"]:
        raise RecordingError(f"{path}: expected a mapping with key 'channels': {{feature channel: recording channel}}, "
                             f"got {type(doc).__name__ if not isinstance(doc, dict) else sorted(doc)}")
    if doc.get("example") is True:
        raise RecordingError(f"{path} is the example channel map: its SNIRF channel names are placeholders, and a file "
                             "that happens to hold them would replay channels nobody chose. Write your device's map "
                             "(./nl inspect FILE --map-template MAP.yaml) and train a decoder on that montage; to feed "
                             "the fNIRS2RL decoders on purpose, copy this file and delete its line 'example: true'")
    cmap = {str(k): v for k, v in doc["channels"].items()}
    if spec is None and set(cmap) == set(CHANNELS):
        spec = DEFAULT_SPEC  # the fNIRS2RL montage, in its own order whatever the file's (a sorted YAML dump)
    if spec is not None:
        unknown = sorted(set(cmap) - set(spec.channels))
        missing = [c for c in spec.channels if c not in cmap]
        if unknown or missing:
            raise RecordingError(f"{path}: 'channels' must name each feature channel {list(spec.channels)} once"
                                 + (f"; unknown {unknown}" if unknown else "") + (f"; missing {missing}" if missing else ""))
        cmap = {k: cmap[k] for k in spec.channels}
    bad = {k: v for k, v in cmap.items()
           if isinstance(v, bool) or not (isinstance(v, int) and v >= 0 or isinstance(v, str) and v.strip())}
    if bad:
        raise RecordingError(f"{path}: 'channels' values must be a recording's channel names such as 'S1_D1 hbo' "
                             f"(SNIRF) or an XDF channel's label or 0-based index, got {bad}")
    taken = [v.strip() if isinstance(v, str) else v for v in cmap.values()]
    dup = sorted({str(v) for v in taken if taken.count(v) > 1})
    if dup:
        raise RecordingError(f"{path}: 'channels' feeds two feature channels from one recording channel: {dup}")
    montage = doc.get("montage", "")
    if not isinstance(montage, str):
        raise RecordingError(f"{path}: 'montage' must be a name (a string), got {montage!r}")
    return ChannelMap(path, {k: (v.strip() if isinstance(v, str) else v) for k, v in cmap.items()}, montage)


def signal_scale(samples: np.ndarray, channels) -> dict[str, float]:
    """Per channel, the median |x| of raw window samples (N, S, C): what an artifact records as the
    scale it was trained on."""
    x = np.abs(np.asarray(samples, np.float64).reshape(-1, len(channels)))
    return {c: float(np.nanmedian(x[:, i])) if len(x) else float("nan") for i, c in enumerate(channels)}


def check_scale(where: str, values: np.ndarray, channels, unit: str, meta: dict, artifact: str) -> None:
    """Refuse a recording whose unit or scale is not the one ``artifact`` (its JSON metadata ``meta``)
    was trained on; artifacts without ``input_unit`` were trained on fNIRS2RL data."""
    want_unit = meta.get("input_unit", FNIRS2RL_UNIT)
    scale = meta.get("input_scale") or {}
    if unit and want_unit != unit and not (unit in UNIT_FACTORS and want_unit in UNIT_FACTORS):
        raise RecordingError(f"{where}: holds {unit}, but the decoder {artifact} was trained on {want_unit}; "
                             f"train a decoder on recordings of this montage (./nl decoders train --recordings ...)")
    got = signal_scale(values[None], channels)
    for c in channels:
        ref = scale.get(c)
        if ref is None or not np.isfinite(ref) or ref <= 0 or not np.isfinite(got[c]):
            continue
        ratio = got[c] / ref
        if not (1 / SCALE_TOLERANCE < ratio < SCALE_TOLERANCE):
            raise RecordingError(f"{where}: channel {c!r} has median |x| {got[c]:.3g} {unit or '(unit not recorded)'}, "
                                 f"{ratio:.3g}x the {ref:.3g} {want_unit} the decoder {artifact} was trained on: "
                                 f"another unit? (expected {want_unit})")
