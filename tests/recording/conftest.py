"""Recording tests run without ROS: message definitions come from the built share/ dirs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from neuroloop_nodes.recording.msgdefs import MessageDefinitions

REPO = Path(__file__).resolve().parents[2]
PREFIXES = [REPO / "ros2_ws" / "install" / "neuroloop_msgs", REPO / ".venv"]
TYPES = ["neuroloop_msgs/msg/FnirsWindow", "neuroloop_msgs/msg/NeuralFeedback", "neuroloop_msgs/msg/Episode",
         "neuroloop_msgs/msg/PolicyWeights", "neuroloop_msgs/msg/LearnerStatus", "std_msgs/msg/String"]


@pytest.fixture(scope="session")
def definitions() -> MessageDefinitions:
    if not (PREFIXES[0] / "share" / "neuroloop_msgs" / "msg" / "FnirsWindow.msg").is_file():
        pytest.fail("neuroloop_msgs is not built: run scripts/setup.sh")
    return MessageDefinitions(PREFIXES)


@pytest.fixture(scope="session")
def typestore(definitions):
    """rosbags' typestore with neuroloop_msgs registered from the .msg files: an independent CDR codec."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for name in TYPES[:5]:
        types.update(get_types_from_msg(definitions.msg_text(name), name))
    ts.register(types)
    return ts


def make_message(ts, type_name: str, i: int):
    """Message i of a type, with a running index in a known field."""
    M = ts.types
    Time, Header = M["builtin_interfaces/msg/Time"], M["std_msgs/msg/Header"]
    hdr = Header(stamp=Time(sec=1726337742 + i, nanosec=454374912), frame_id="fnirs")
    f32 = lambda *a: np.asarray(a, dtype=np.float32)  # noqa: E731
    if type_name == "std_msgs/msg/String":
        return M[type_name](data=f"hello {i}")
    kw = {n: _default(ts, d) for n, d in _fields(ts, type_name)}
    kw["header"] = hdr
    short = type_name.split("/")[-1]
    key = {"FnirsWindow": "window_index", "NeuralFeedback": "window_index", "Episode": "episode_id",
           "PolicyWeights": "version", "LearnerStatus": "updates"}[short]
    kw[key] = i
    if short == "FnirsWindow":
        kw.update(participant="002", channel_names=["L_O_DSI", "R_D_DSphi"], n_samples=2,
                  samples=f32(1, 2, 3, 4) * i, features=f32(0.5, 0.25), continuous_label=0.625)
    if short == "NeuralFeedback":
        kw.update(predicted_class=2, confidence=0.75, decoder_id="mlp:abc")
    return M[type_name](**kw)


def _fields(ts, type_name):
    return ts.fielddefs[type_name][1]


def _default(ts, desc):
    """A zero value for a rosbags field description."""
    kind, arg = desc
    from rosbags.typesys.store import Nodetype

    if kind == Nodetype.BASE:
        t = arg[0]
        return "" if t == "string" else False if t == "bool" else 0.0 if t.startswith("float") else 0
    if kind == Nodetype.NAME:
        return ts.types[arg](**{n: _default(ts, d) for n, d in _fields(ts, arg)})
    if kind in (Nodetype.SEQUENCE, Nodetype.ARRAY):
        sub, _n = arg
        if sub[0] == Nodetype.BASE and sub[1][0] not in ("string", "wstring"):
            dtype = {"bool": np.bool_, "float32": np.float32, "float64": np.float64, "uint8": np.uint8, "int8": np.int8,
                     "uint16": np.uint16, "int16": np.int16, "uint32": np.uint32, "int32": np.int32,
                     "uint64": np.uint64, "int64": np.int64}[sub[1][0]]
            return np.zeros(_n if kind == Nodetype.ARRAY else 0, dtype)
        return []
    raise AssertionError(desc)
