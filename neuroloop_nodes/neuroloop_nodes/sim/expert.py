"""Scripted near-optimal expert for FetchPickAndPlace-v4.

Why a scripted expert: the dataset's continuous optimality label is the
distance between the executed action and what near-optimal policies would do
in the same state and goal (docs/design.md 4). The authors used 10 trained
DDPG policies; a scripted controller is deterministic, needs no training and
solves the task, so it is our reference policy for labelling demonstrations
and for the simulated participant.

The controller is *stateless*: the phase is inferred from the observation
alone (gripper-object offset and finger opening), so it can label any
recorded (state, goal) pair, not only its own rollouts.

Observation layout (gymnasium-robotics Fetch, 25-D): grip_pos 0:3,
object_pos 3:6, object_rel_pos 6:9 (object - gripper), gripper_state 9:11
(the two finger joint positions, 0 = closed, ~0.05 = fully open), object_rot
11:14, object_velp 14:17, object_velr 17:20, grip_velp 20:23, gripper_vel
23:25. Action: (dx, dy, dz, gripper) in [-1, 1]; one unit of dx moves the
mocap target 5 cm; gripper +1 opens, -1 closes.
"""

from __future__ import annotations

import numpy as np

from neuroloop_nodes.types import ACTION_DIM, GOAL_DIM, OBS_DIM

__all__ = [
    "ExpertParams",
    "expert_action",
    "expert_actions",
    "action_deviation",
    "action_deviations",
]


class ExpertParams:
    """Thresholds of the scripted controller (metres; finger joint units).

    Chosen by rollouts on FetchPickAndPlace-v4 (the box is 5 cm wide, so a
    grasped box holds the fingers at about 0.024 each, 0.048 in sum).
    """

    gain = 10.0  # action per metre of error (1/0.05 would jump in one step)
    xy_align = 0.012  # horizontal gripper-object distance to start descending
    hover = 0.05  # height above the object while aligning
    grasp_dist = 0.012  # 3-D gripper-object distance at which we close
    open_sum = 0.07  # finger sum above which the gripper counts as open
    closed_sum = 0.035  # below this the fingers closed on nothing: missed grasp
    held_dist = 0.03  # object this close to the closed gripper counts as held


def _unit_gripper(open_: np.ndarray) -> np.ndarray:
    return np.where(open_, 1.0, -1.0)


def expert_actions(obs: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
    """Vectorised expert: obs (N, 25), desired_goal (N, 3) or (3,) -> (N, 4).

    Phases, in priority order:
      held      object near the gripper and fingers closed on it -> move the
                object to the goal, keep closed;
      grasp     gripper at the object with fingers still open -> close;
      descend   aligned above the object -> go down onto it, open;
      approach  otherwise -> go to a hover point above the object, open
                (this also re-opens after a missed grasp).
    """
    obs = np.asarray(obs, dtype=np.float64)
    if obs.ndim == 1:
        obs = obs[None]
    if obs.shape[-1] != OBS_DIM:
        raise ValueError(f"expert_actions: obs must have {OBS_DIM} columns, got shape {obs.shape}")
    goal = np.broadcast_to(np.asarray(desired_goal, dtype=np.float64), (obs.shape[0], GOAL_DIM))
    p = ExpertParams
    grip = obs[:, 0:3]
    obj = obs[:, 3:6]
    rel = obs[:, 6:9]
    fingers = obs[:, 9:11].sum(axis=1)
    dist = np.linalg.norm(rel, axis=1)
    dist_xy = np.linalg.norm(rel[:, :2], axis=1)

    is_open = fingers > p.open_sum
    held = (dist < p.held_dist) & ~is_open & (fingers > p.closed_sum)
    grasp = ~held & (dist < p.grasp_dist)
    descend = ~held & ~grasp & (dist_xy < p.xy_align)
    approach = ~(held | grasp | descend)

    target = grip.copy()
    target[held] = grip[held] + (goal[held] - obj[held])
    target[descend] = obj[descend]
    hover = obj + np.array([0.0, 0.0, p.hover])
    target[approach] = hover[approach]
    # While approaching from below the hover height, rise first so the fingers
    # do not sweep the box off the table.
    low = approach & (grip[:, 2] < obj[:, 2] + 0.5 * p.hover) & (dist_xy > 2 * p.xy_align)
    target[low, :2] = grip[low, :2]

    act = np.zeros((obs.shape[0], ACTION_DIM))
    act[:, :3] = np.clip(p.gain * (target - grip), -1.0, 1.0)
    act[grasp, :3] = 0.0
    act[:, 3] = _unit_gripper(~(held | grasp))
    return act.astype(np.float32)


def expert_action(obs: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
    """Expert action (4,) in [-1, 1] for one observation (25,) and goal (3,)."""
    return expert_actions(np.asarray(obs)[None], desired_goal)[0]


def action_deviations(actions: np.ndarray, obs: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
    """Per-row Euclidean distance between actions (N, 4) and the expert's.

    The whole 4-D action counts (the reference summed only the gripper
    component, a bug; docs/design.md 4). Actions are clipped to the
    env's [-1, 1] box first, since that is what the env executes.
    """
    actions = np.clip(np.asarray(actions, dtype=np.float64).reshape(-1, ACTION_DIM), -1.0, 1.0)
    ref = expert_actions(obs, desired_goal).astype(np.float64)
    if ref.shape[0] != actions.shape[0]:
        raise ValueError(f"action_deviations: {actions.shape[0]} actions but {ref.shape[0]} observations")
    return np.linalg.norm(actions - ref, axis=1)


def action_deviation(action: np.ndarray, obs: np.ndarray, desired_goal: np.ndarray) -> float:
    """Euclidean distance of one action (4,) from the expert action."""
    return float(action_deviations(np.asarray(action)[None], np.asarray(obs)[None], desired_goal)[0])
