"""The core's one window type: what every window source and the live windower yield, without ROS.

The replay node turns a ``WindowOut`` into an ``FnirsWindow`` message (nodes/convert.py) only at
the node boundary; the sources (recorded.py, participant.py, live.py) and the windower build
them, so they are testable without a graph. (``data.features.WindowSet`` is many windows as
columns, for training and evaluation.)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from neuroloop_nodes.data.features import FeatureSpec, WindowSet
from neuroloop_nodes.types import GRANULARITIES

KINDS = ("recording", "participant", "live")  # FnirsWindow.SOURCE_RECORDING / _PARTICIPANT / _LIVE


@dataclass
class WindowOut:
    index: int  # FnirsWindow.window_index: running index of the stream
    recording_time: float  # the window's last sample on the recording's (or live stream's) clock, seconds
    samples: np.ndarray  # (window_samples, channels) on the uniform grid
    features: np.ndarray  # (n_features,)
    spec: FeatureSpec
    kind: str  # one of KINDS
    participant: str = ""
    condition: str = ""  # RW / RP, "" when unknown (a live stream)
    episode_id: int = -1  # the episode (and step) the window belongs to, -1 if none
    step_index: int = -1
    labels: dict[str, float] = field(default_factory=dict)  # ground truth, when known (evaluation only)
    synthetic: bool = False
    segment: int = 0  # a live stream's contiguous segment (increments after every gap; sources/windower.py)

    @property
    def end_time(self) -> float:
        """The window's last grid point on its stream's clock (the live windower's name for recording_time)."""
        return self.recording_time

    @property
    def labels_known(self) -> bool:
        return all(np.isfinite(self.labels.get(k, np.nan)) for k in GRANULARITIES)


def from_window_set(ws: WindowSet, i: int, index: int, kind: str, episode_id: int | None = None,
                    step_index: int = -1, participant: str | None = None, synthetic: bool = False) -> WindowOut:
    """Window ``i`` of a WindowSet, with its provenance and labels."""
    return WindowOut(index=int(index), recording_time=float(ws.end_time[i]), samples=ws.samples[i],
                     features=ws.features[i], spec=ws.spec, kind=kind,
                     participant=str(ws.participant[i]) if participant is None else participant,
                     condition=str(ws.condition[i]),
                     episode_id=int(ws.episode[i]) if episode_id is None else int(episode_id),
                     step_index=int(step_index), labels={k: float(v[i]) for k, v in ws.labels.items()},
                     synthetic=synthetic)
