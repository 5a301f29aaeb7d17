"""TaskData pickles: the robot episodes of one session.

The fNIRS2RL pickles are a dict ``{0: episode, 1: episode, ...,
"NumberOfDemos": N}``; each episode is a dict of per-step lists where index
0 is the reset (action and reward ``None``/0) and indices 1..T the steps:
``timestamps`` (POSIX seconds, task clock), ``timestamps_datetime``,
``states`` (25-D Fetch observations), ``actions``/``chosen_actions``,
``optimal_actions``, ``rewards``, plus ``seed``, ``steps``, ``condition``,
``environment_name``. We additionally read ``desired_goal`` (required for
the robot task) and, when present, ``achieved_goals``, ``is_success`` and
the per-step labels; synthetic pickles carry ``synthetic: True``.

Unpickling executes code from the file: only load datasets you trust (the
real files also need torch importable, they hold torch tensors).
"""

from __future__ import annotations

import pickle
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from neuroloop_nodes.data.errors import DataFormatError
from neuroloop_nodes.types import ACTION_DIM, GOAL_DIM, OBS_DIM

LABEL_KEYS = {"continuous": "continuous_optimal", "binary": "binary_optimal", "ternary": "discrete_optimal"}
SUCCESS_DISTANCE = 0.05  # FetchPickAndPlace distance_threshold


@dataclass
class TaskEpisode:
    index: int
    seed: int | None
    times: np.ndarray  # (T+1,) task clock, index 0 = reset
    states: np.ndarray  # (T+1, 25)
    actions: np.ndarray  # (T, 4)
    rewards: np.ndarray  # (T,)
    desired_goal: np.ndarray  # (3,)
    achieved_goals: np.ndarray  # (T+1, 3)
    successes: np.ndarray  # (T,) bool
    labels: dict[str, np.ndarray] = field(default_factory=dict)  # (T,) per granularity, when stored


@dataclass
class TaskData:
    path: Path
    episodes: list[TaskEpisode]
    synthetic: bool
    meta: dict

    @property
    def first_time(self) -> float | None:
        return float(self.episodes[0].times[0]) if self.episodes else None


def _stack(seq, dim: int, path: Path, ep: int, key: str) -> np.ndarray:

    try:
        arr = np.asarray([np.asarray(x, dtype=np.float64).reshape(-1) for x in seq], dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise DataFormatError(path, f"episode {ep}: cannot read '{key}' as numbers: {exc}", column=key) from exc
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise DataFormatError(path, f"episode {ep}: '{key}' must hold {dim}-D vectors, got shape {arr.shape}", column=key)
    if not np.all(np.isfinite(arr)):
        raise DataFormatError(path, f"episode {ep}: '{key}' contains NaN/inf", row=int(np.argwhere(~np.isfinite(arr))[0][0]), column=key)
    return arr


# What a TaskData pickle may build: numpy arrays, dtypes and scalars, pandas timestamps (the recorded
# sessions' times), builtin containers, and the torch tensors the fNIRS2RL recordings may hold. Any
# other global (os.system, builtins.eval, a class with a __reduce__) is refused before it is looked up.
_TASKDATA_GLOBALS = {
    ("numpy", "ndarray"), ("numpy", "dtype"),
    ("numpy.core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"), ("numpy._core.multiarray", "scalar"),
    ("pandas._libs.tslibs.timestamps", "_unpickle_timestamp"), ("pandas._libs.tslibs.timedeltas", "_timedelta_unpickle"),
    ("datetime", "datetime"), ("datetime", "date"), ("datetime", "timedelta"), ("datetime", "timezone"),
    ("collections", "OrderedDict"), ("builtins", "set"), ("builtins", "frozenset"), ("builtins", "complex"),
    ("builtins", "slice"), ("builtins", "bytearray"),
    ("torch._utils", "_rebuild_tensor_v2"), ("torch._utils", "_rebuild_tensor"), ("torch", "FloatStorage"),
    ("torch", "DoubleStorage"), ("torch", "LongStorage"), ("torch", "IntStorage"), ("torch", "BoolStorage"),
}


class _TaskDataUnpickler(pickle.Unpickler):
    """pickle.Unpickler that builds only ``_TASKDATA_GLOBALS`` (numpy dtype classes too): a TaskData
    file is data, and a crafted one must not run code when a dataset is loaded."""

    def find_class(self, module: str, name: str):
        if (module, name) in _TASKDATA_GLOBALS or (module == "numpy.dtypes" and name.endswith("DType")):
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"it names {module}.{name}, which a TaskData file has no use for (refused: "
                                     "only numpy, pandas-timestamp, builtin and torch-tensor data is read)")


def read_taskdata(path: str | Path) -> TaskData:
    """Read and validate a TaskData pickle (restricted: ``_TaskDataUnpickler``); errors name the
    file, episode and key."""

    path = Path(path)
    try:
        with open(path, "rb") as fh:
            raw = _TaskDataUnpickler(fh).load()
    except (pickle.UnpicklingError, EOFError, AttributeError, ModuleNotFoundError, ValueError, TypeError,
            IndexError, MemoryError, OverflowError) as exc:
        raise DataFormatError(path, f"not a readable TaskData pickle: {exc}") from exc
    if not isinstance(raw, dict):
        raise DataFormatError(path, f"expected a dict of episodes, got {type(raw).__name__}")
    n = raw.get("NumberOfDemos")
    keys = sorted(k for k in raw if isinstance(k, (int, np.integer)))
    if isinstance(n, (int, np.integer)) and n != len(keys):
        raise DataFormatError(path, f"NumberOfDemos is {n} but {len(keys)} episodes are stored", column="NumberOfDemos")
    episodes = []
    for k in keys:
        e = raw[k]
        for key in ("timestamps", "states", "desired_goal"):
            if key not in e:
                raise DataFormatError(path, f"episode {k}: key missing", column=key)
        act_key = "chosen_actions" if "chosen_actions" in e else "actions"
        if act_key not in e:
            raise DataFormatError(path, f"episode {k}: no 'chosen_actions' or 'actions'", column="actions")
        times = np.asarray(e["timestamps"], dtype=np.float64)
        states = _stack(e["states"], OBS_DIM, path, k, "states")
        T = len(states) - 1
        if T < 1 or len(times) != T + 1:
            raise DataFormatError(path, f"episode {k}: {len(times)} timestamps for {len(states)} states", column="timestamps")
        if np.any(np.diff(times) <= 0):
            i = int(np.argmax(np.diff(times) <= 0)) + 1
            raise DataFormatError(path, f"episode {k}: timestamps must increase strictly", row=i, column="timestamps")
        acts = list(e[act_key])
        if len(acts) == T + 1:
            acts = acts[1:]  # index 0 is the reset, action None
        actions = _stack(acts, ACTION_DIM, path, k, act_key)
        rew = e.get("rewards")
        rewards = np.asarray(rew[1:] if rew is not None and len(rew) == T + 1 else
                             (rew if rew is not None else np.full(T, np.nan)), dtype=np.float64)
        goal = np.asarray(e["desired_goal"], dtype=np.float64)
        goal = goal[0] if goal.ndim == 2 else goal
        if goal.shape != (GOAL_DIM,):
            raise DataFormatError(path, f"episode {k}: desired_goal must be 3-D, got {goal.shape}", column="desired_goal")
        ach = (_stack(e["achieved_goals"], GOAL_DIM, path, k, "achieved_goals") if "achieved_goals" in e
               else states[:, 3:6])  # Fetch: the achieved goal is the object position
        dist = np.linalg.norm(ach[1:] - goal, axis=1)
        succ = dist < SUCCESS_DISTANCE
        if not np.all(np.isfinite(rewards)):
            rewards = -(~succ).astype(np.float64)
        labels = {}
        for g, key in LABEL_KEYS.items():
            if key in e:
                v = list(e[key])
                v = v[1:] if len(v) == T + 1 else v
                labels[g] = np.asarray(v, dtype=np.float64)
        episodes.append(TaskEpisode(int(k), e.get("seed"), times, states, actions, rewards, goal, ach, succ, labels))
    meta = {k: v for k, v in raw.items() if not isinstance(k, (int, np.integer))}
    return TaskData(path, episodes, bool(raw.get("synthetic", False)), meta)


def write_taskdata(path: str | Path, episodes: list[dict], meta: dict) -> None:
    """Write episodes (dicts in the fNIRS2RL per-step-list form) plus meta keys."""
    out: dict = {i: e for i, e in enumerate(episodes)}
    out["NumberOfDemos"] = len(episodes)
    out.update(meta)
    with open(path, "wb") as fh:
        pickle.dump(out, fh, protocol=4)
