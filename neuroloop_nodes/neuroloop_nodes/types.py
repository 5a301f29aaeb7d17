"""Plain data types shared by the core subsystems (no ROS, no torch).

These are the contract between the data/decoder side and the learner side:
the dataset yields ``Episode`` objects, a decoder yields a ``DecodeResult`` per
window (the same type the feedback matcher holds until its step comes), the
per-step ``Feedback`` of an episode is built from those, and the learner
consumes episodes and feedback. Keep them small and numpy-only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np

OBS_DIM = 25
GOAL_DIM = 3
ACTION_DIM = 4


class Granularity(str, Enum):
    """Decoder output granularity (the paper's term)."""

    BINARY = "binary"  # 0 = optimal, 1 = not optimal
    TERNARY = "ternary"  # 0 = optimal, 1 = suboptimal, 2 = not optimal
    CONTINUOUS = "continuous"  # error estimate in [0, 1], 0 = agrees with experts

    @property
    def n_classes(self) -> int:
        return {"binary": 2, "ternary": 3, "continuous": 0}[self.value]


class InteractionTask(str, Enum):
    PASSIVE = "passive"  # condition RW: participant watches the robot
    ACTIVE = "active"  # condition RP: participant teleoperates the robot
    POOLED = "pooled"

    @property
    def condition_code(self) -> str:
        return {"passive": "RW", "active": "RP", "pooled": "R*"}[self.value]


# The values, in order, where a parameter or CLI option offers them as choices.
GRANULARITIES: tuple[str, ...] = tuple(g.value for g in Granularity)
INTERACTION_TASKS: tuple[str, ...] = tuple(t.value for t in InteractionTask)
# what a causal simulated participant's brain reacts to: the action error and the task events, or one alone
PARTICIPANT_DRIVES: tuple[str, ...] = ("both", "action", "events")


@dataclass
class Episode:
    """One episode of Fetch transitions, T steps.

    obs and achieved_goal have T+1 rows (the final observation included);
    actions, rewards and the labels have T rows. desired_goal is constant
    within an episode in Fetch, stored once.
    """

    obs: np.ndarray  # (T+1, OBS_DIM) float32
    achieved_goal: np.ndarray  # (T+1, GOAL_DIM) float32
    desired_goal: np.ndarray  # (GOAL_DIM,) float32
    actions: np.ndarray  # (T, ACTION_DIM) float32
    rewards: np.ndarray  # (T,) float32, the env's sparse reward (-1 / 0)
    successes: np.ndarray  # (T,) bool, info["is_success"] after each step
    episode_id: int = 0
    source: str = "online"  # "online" | "demonstration" | "evaluation"
    participant: str = ""
    step_times: np.ndarray | None = None  # (T,) float64 seconds, task clock
    # Ground-truth optimality labels per step (demonstrations only; evaluation use).
    labels: dict[str, np.ndarray] = field(default_factory=dict)  # granularity -> (T,)

    @property
    def n_steps(self) -> int:
        return int(self.actions.shape[0])

    def validate(self, where: str = "episode", obs_dim: int = OBS_DIM, goal_dim: int = GOAL_DIM,
                 action_dim: int = ACTION_DIM) -> None:
        """Raise ValueError naming the field whose shape or values are wrong."""
        acts = np.asarray(self.actions)
        t = acts.shape[0] if acts.ndim == 2 else -1
        if t < 1:
            raise ValueError(f"{where}: field 'actions' must have shape (T>=1, {action_dim}), got {acts.shape}")
        expect = {
            "obs": (t + 1, obs_dim),
            "achieved_goal": (t + 1, goal_dim),
            "desired_goal": (goal_dim,),
            "actions": (t, action_dim),
            "rewards": (t,),
            "successes": (t,),
        }
        for name, shape in expect.items():
            got = np.shape(getattr(self, name))
            if got != shape:
                raise ValueError(f"{where}: field '{name}' must have shape {shape}, got {got}")
            if not np.all(np.isfinite(np.asarray(getattr(self, name), dtype=np.float64))):
                raise ValueError(f"{where}: field '{name}' contains NaN or inf")


def _no_probabilities() -> np.ndarray:
    return np.empty(0, np.float32)


@dataclass(frozen=True)
class DecodeResult:
    """One decoded window: what a decoder returns and what the feedback matcher waits with.

    predicted_class is -1 for the continuous granularity, where error_estimate (a regressor's
    output in [0, 1]) carries the signal; error_estimate is NaN for classifiers. probabilities
    (the classifier's, empty for continuous or where a message carried none) is left out of
    equality: two results that decode alike are equal.
    """

    predicted_class: int
    confidence: float
    error_estimate: float
    probabilities: np.ndarray = field(default_factory=_no_probabilities, compare=False)

    def __setstate__(self, state: dict) -> None:
        # a checkpoint written before this type replaced loop.matcher.Decoded holds its three fields
        self.__dict__.update({"probabilities": _no_probabilities(), **state})


@dataclass
class Feedback:
    """Decoded neural signal for the T steps of one episode.

    predicted_class = -1 marks a step with no feedback (no window decoded
    for it); for the continuous granularity predicted_class is -1 and
    error_estimate carries the signal.
    """

    granularity: Granularity
    predicted_class: np.ndarray  # (T,) int64, -1 = none
    confidence: np.ndarray  # (T,) float32 in [0, 1]
    error_estimate: np.ndarray | None = None  # (T,) float32 in [0, 1] (continuous)
