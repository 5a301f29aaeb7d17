"""Two decoders by where a window comes from (registered as "routed").

Why (issue 41): the best decoder of a recorded session and the best decoder of the participant
watching the robot are not the same. The recorded windows (the demonstrations') are decoded best by
the per-participant calibrated bundle fitted on the recorded sessions; the simulated participant's
online windows by its calibration-session sequence decoder (decoders/sequence.py: online window r
0.455 against the bundle's 0.376 at the loop's 5-s delay, docs/results/decoders). One decoder node
serves both topics' windows, so this decoder holds one of each and hands every window to the one
for its ``source`` (``SOURCE_RECORDING`` -> ``recorded``, a simulated participant's or a live
stream's -> ``online``). Each member keeps its own way of decoding: the bundle routes by participant
and session, the sequence decoder reads a window with its episode's earlier ones (adding no delay).

The artifact is a small JSON naming the two member artifacts (paths relative to it), each saved as
itself.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from neuroloop_nodes.decoders.artifact import ArtifactError
from neuroloop_nodes.decoders.protocol import RoutingDecoder, StreamDecoder
from neuroloop_nodes.decoders.registry import register
from neuroloop_nodes.types import DecodeResult, Granularity

__all__ = ["RoutedDecoder", "SOURCE_RECORDING"]

SOURCE_RECORDING = 0  # FnirsWindow.SOURCE_RECORDING (the message's constant; this layer has no ROS)


@register("routed")
class RoutedDecoder:
    name = "routed"
    requires_artifact = True  # made of two fitted decoders (./nl up's prepare step builds it)

    def __init__(self, recorded=None, online=None, recorded_path: str = "", online_path: str = "") -> None:
        if recorded is None or online is None:
            raise ValueError("a routed decoder needs both members: 'recorded' (recorded windows) and 'online' "
                             "(the participant's windows about the robot)")
        if Granularity(recorded.granularity) is not Granularity(online.granularity):
            raise ValueError(f"routed decoder: the recorded member decodes {Granularity(recorded.granularity).value!r} "
                             f"but the online member {Granularity(online.granularity).value!r}")
        ids = [getattr(m, "input_spec_id", None) for m in (recorded, online)]
        if ids[0] != ids[1]:
            raise ValueError(f"routed decoder: the members read different inputs (feature spec {ids[0]!r} and "
                             f"{ids[1]!r}); one node computes one feature vector per window")
        self.recorded, self.online = recorded, online
        # how each member decodes, asked once (a protocol check is slow per batch), as the decoder node asks
        self._ways = {id(m): ("stream" if isinstance(m, StreamDecoder) else "routes" if isinstance(m, RoutingDecoder)
                              else "batch") for m in (recorded, online)}
        self.recorded_path, self.online_path = str(recorded_path), str(online_path)
        self.granularity = Granularity(recorded.granularity)
        self.feature_spec, self.normaliser = recorded.feature_spec, recorded.normaliser

    @property
    def input_spec_id(self) -> str:
        return self.recorded.input_spec_id

    def decode_batch(self, x: np.ndarray):
        """Windows of unknown source: the recorded member's."""
        return self.recorded.decode_batch(x)

    def decode(self, x: np.ndarray) -> DecodeResult:
        return self.recorded.decode(x)

    def decode_sources(self, x: np.ndarray, sources, participants, episodes, sessions, start_times):
        """As decode_batch, each window by the member for its source, in arrival order within each member
        (the sequence decoder's history depends on it); rows come back in the input's order."""
        x = np.asarray(x)
        src = np.asarray(sources)
        out = None
        for recorded in (True, False):
            rows = np.flatnonzero((src == SOURCE_RECORDING) == recorded)
            if rows.size == 0:
                continue
            member = self.recorded if recorded else self.online
            pick = lambda seq: [seq[i] for i in rows]  # noqa: E731
            way = self._ways[id(member)]
            if way == "stream":
                got = member.decode_stream(x[rows], pick(participants), pick(episodes))
            elif way == "routes":
                got = member.decode_windows(x[rows], pick(participants), pick(sessions), pick(start_times))
            else:
                got = member.decode_batch(x[rows])
            if out is None:
                out = [np.zeros((len(x),) + np.shape(a)[1:], np.asarray(a).dtype) for a in got]
            out = [_fill(o, rows, np.asarray(a)) for o, a in zip(out, got)]
        return tuple(out)

    # ------------------------------------------------------------------ artifacts
    def save(self, path: str | Path, extra: dict | None = None) -> Path:
        """The JSON naming the members' artifacts (already saved), relative to it."""
        path = Path(path).with_suffix("")
        if not self.recorded_path or not self.online_path:
            raise ValueError("routed decoder: save the members first and give their artifact paths")
        meta = {"decoder": self.name, "granularity": self.granularity.value,
                "recorded": os.path.relpath(self.recorded_path, path.parent),
                "online": os.path.relpath(self.online_path, path.parent)}
        meta.update(extra or {})
        path.parent.mkdir(parents=True, exist_ok=True)
        path.with_suffix(".json").write_text(json.dumps(meta, indent=2, default=str))
        return path.with_suffix(".json")

    @classmethod
    def load(cls, path: str | Path, feature_spec=None) -> "RoutedDecoder":
        # lazy: the registry's loader imports every built-in decoder; this module is one of them
        from neuroloop_nodes.decoders.registry import load_artifact

        meta_path = Path(path).with_suffix(".json")
        meta = json.loads(meta_path.read_text())
        members = {}
        for key in ("recorded", "online"):
            rel = meta.get(key)
            if not isinstance(rel, str) or not rel:
                raise ArtifactError(f"{meta_path}: field {key!r} must name the {key} member's artifact, got {rel!r}")
            member_path = meta_path.parent / rel
            if not member_path.with_suffix(".json").is_file():
                raise ArtifactError(f"{meta_path}: field {key!r} names {member_path}, which has no "
                                    f"{member_path.with_suffix('.json').name}")
            members[key] = (load_artifact(member_path, feature_spec=feature_spec), str(member_path))
        return cls(members["recorded"][0], members["online"][0], members["recorded"][1], members["online"][1])


def _fill(out: np.ndarray, rows: np.ndarray, a: np.ndarray) -> np.ndarray:
    """out[rows] = a, where the members' probability columns may differ (a regression member has none):
    the wider one is kept, the narrower padded with zeros."""
    if out.ndim == 2 and a.ndim == 2 and a.shape[1] != out.shape[1]:
        k = max(a.shape[1], out.shape[1])
        out = np.pad(out, ((0, 0), (0, k - out.shape[1])))
        a = np.pad(a, ((0, 0), (0, k - a.shape[1])))
    out[rows] = a
    return out
