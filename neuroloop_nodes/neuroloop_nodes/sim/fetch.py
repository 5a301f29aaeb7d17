"""Fetch environments (gymnasium-robotics) behind a small, fast interface.

``make_env("FetchPickAndPlace-v4")`` returns a :class:`FetchEnv`: reset and
step return plain float32 arrays (observation, achieved goal, desired goal),
``compute_reward`` is the env's own vectorised sparse reward, and
``rollout`` plays one episode with a policy into a :class:`~neuroloop_nodes.types.Episode`.

Why a wrapper: gymnasium 1.x wrappers do not forward attributes
(``env.unwrapped.compute_reward`` is the reward the learner needs for HER),
and the learner wants episodes, not dicts. We step ``env.unwrapped``
directly and count the time limit ourselves (``max_episode_steps``, 50 by
default), which skips the order-enforcing and checker wrappers on the hot
path; the dynamics, observations, rewards and ``is_success`` are exactly the
env's own.

Fast path (``fast=True``, the default): ``step`` replays the env's own
``step`` (clip, ``_set_action``, ``ctrl_set_action``, ``mocap_set_action``,
``mj_step``, ``_step_callback``, ``_get_obs``, ``_is_success``,
``compute_reward``) with the MuJoCo ids resolved once instead of by name on
every call; the same float operations in the same order, so observations
are bit-identical to the env's (``tests/agent/test_fetch_env.py`` checks it
against ``gymnasium.make``). ``fast=False`` calls ``env.unwrapped.step``.

Determinism: the v4 envs call ``mj_resetData`` on reset, so an episode
depends only on the env's ``np_random`` state and the actions. That state is
exposed (``rng_state``/``set_rng_state``) so a trainer can checkpoint and
resume bit-identically.
"""

from __future__ import annotations

import sys
from typing import Callable

import numpy as np

from neuroloop_nodes.types import Episode
from neuroloop_nodes.defaults import ENV_ID, MAX_EPISODE_STEPS

__all__ = ["FetchEnv", "make_env", "SUPPORTED_ENVS", "import_gymnasium_robotics"]

SUPPORTED_ENVS = ("FetchPickAndPlace-v4", "FetchReach-v4", "FetchPush-v4", "FetchSlide-v4")

Policy = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]  # (obs, ag, g) -> action


def import_gymnasium_robotics():
    """``import gymnasium_robotics`` without its Adroit notice.

    On import, gymnasium-robotics prints a notice from the farama_notifications
    package to stderr when its version has one; for 1.2.1-1.4.2 that is a
    note about the Adroit hand envs' rewards, which we do not use. Every node
    printed it. Only that notice is dropped (matched by its text); any other
    notice for the installed version still prints.
    """

    if "gymnasium_robotics" not in sys.modules:
        try:
            # only where an env is built
            import farama_notifications

            notes = farama_notifications.notifications.get("gymnasium_robotics", {})
            adroit = getattr(farama_notifications, "GYMNASIUM_ROBOTICS_ADROIT_WARNING", None)
            for version in [v for v, text in notes.items() if adroit is not None and text == adroit]:
                del notes[version]
        except ImportError:  # pragma: no cover - a dependency of gymnasium-robotics
            pass
    # gymnasium-robotics only where an env is built
    import gymnasium_robotics

    return gymnasium_robotics


class FetchEnv:
    """A goal-conditioned Fetch env with array-valued reset/step."""

    def __init__(self, env_id: str = ENV_ID, max_episode_steps: int = MAX_EPISODE_STEPS, fast: bool = True) -> None:
        if env_id not in SUPPORTED_ENVS:
            raise ValueError(f"env_id must be one of {SUPPORTED_ENVS}, got {env_id!r}")
        if max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be >= 1, got {max_episode_steps}")
        # gymnasium only where an env is built
        import gymnasium

        gymnasium.register_envs(import_gymnasium_robotics())
        self.env_id = env_id
        self.max_episode_steps = int(max_episode_steps)
        self._gym = gymnasium.make(env_id, max_episode_steps=max_episode_steps)
        self.raw = self._gym.unwrapped
        space = self.raw.observation_space
        self.obs_dim = int(space["observation"].shape[0])
        self.goal_dim = int(space["desired_goal"].shape[0])
        self.action_dim = int(self.raw.action_space.shape[0])
        self.max_action = float(self.raw.action_space.high[0])
        self._goal = np.zeros(self.goal_dim, np.float32)
        self._t = 0
        self.fast = fast
        if fast:
            self._prepare_fast_path()

    def _prepare_fast_path(self) -> None:
        # MuJoCo only where the simulator runs (it fixes its GL backend when imported)
        import mujoco

        raw, m = self.raw, self.raw.model
        self._mj = mujoco
        site = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n)  # noqa: E731
        joint = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)  # noqa: E731
        self._grip = site("robot0:grip")
        self._obj = site("object0") if raw.has_object else -1
        robot = [n for n in raw._model_names.joint_names if n.startswith("robot")]
        for n in robot[-2:]:
            if m.jnt_type[joint(n)] not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
                raise RuntimeError("fast path expects 1-dof gripper joints")
        self._grip_qpos = np.array([m.jnt_qposadr[joint(n)] for n in robot[-2:]])
        self._grip_qvel = np.array([m.jnt_dofadr[joint(n)] for n in robot[-2:]])
        self._fingers = [m.jnt_qposadr[joint(n)] for n in ("robot0:l_gripper_finger_joint", "robot0:r_gripper_finger_joint")]
        welds = []
        for eq_type, o1, o2 in zip(m.eq_type, m.eq_obj1id, m.eq_obj2id):
            if eq_type != mujoco.mjtEq.mjEQ_WELD:
                continue
            mid = m.body_mocapid[o1]
            welds.append((mid, o2) if mid != -1 else (m.body_mocapid[o2], o1))
        self._welds = welds
        n_ctrl = 2  # ctrl_set_action gets the gripper pair of BaseFetchEnv._set_action's action
        self._ctrl = [(i, int(m.actuator_biastype[i]), int(m.jnt_qposadr[m.actuator_trnid[i, 0]]))
                      for i in range(n_ctrl)] if m.nu > 0 else []
        self._nmocap7 = m.nmocap * 7
        self._dt = raw.n_substeps * m.opt.timestep
        self._low, self._high = raw.action_space.low, raw.action_space.high
        self._jacp = np.zeros((3, m.nv))
        self._jacr = np.zeros((3, m.nv))

    # -- gym-like API ---------------------------------------------------------
    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Start an episode; returns (obs, achieved_goal, desired_goal) as float32."""
        d, _ = self.raw.reset(seed=seed)
        self._t = 0
        self._goal = d["desired_goal"].astype(np.float32)
        return d["observation"].astype(np.float32), d["achieved_goal"].astype(np.float32), self._goal.copy()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, bool, bool]:
        """Returns (obs, achieved_goal, reward, is_success, truncated)."""
        action = np.asarray(action, dtype=np.float32)
        if action.shape != (self.action_dim,):
            raise ValueError(f"action must have shape ({self.action_dim},), got {action.shape}")
        if self.fast:
            obs, ag, reward, success = self._fast_step(action)
        else:
            d, reward, _, _, info = self.raw.step(action)
            obs, ag, success = d["observation"], d["achieved_goal"], info["is_success"]
        self._t += 1
        return (obs.astype(np.float32), ag.astype(np.float32), float(reward), bool(success),
                self._t >= self.max_episode_steps)

    def _fast_step(self, action: np.ndarray):
        raw, m, d, mj = self.raw, self.raw.model, self.raw.data, self._mj
        # BaseRobotEnv.step + BaseFetchEnv._set_action
        action = np.clip(action, self._low, self._high).copy()
        pos_ctrl, g = action[:3], action[3]
        pos_ctrl *= 0.05
        gripper_ctrl = np.array([g, g])
        if raw.block_gripper:
            gripper_ctrl = np.zeros_like(gripper_ctrl)
        a = np.concatenate([pos_ctrl, [1.0, 0.0, 1.0, 0.0], gripper_ctrl])
        # mujoco_utils.ctrl_set_action
        ctrl = a[self._nmocap7:]
        for i, bias, qadr in self._ctrl:
            d.ctrl[i] = ctrl[i] if bias == 0 else d.qpos[qadr] + ctrl[i]
        # mujoco_utils.mocap_set_action (+ reset_mocap2body_xpos)
        mocap = a[: self._nmocap7].reshape(m.nmocap, 7)
        for mid, body in self._welds:
            d.mocap_pos[mid][:] = d.xpos[body]
            d.mocap_quat[mid][:] = d.xquat[body]
        d.mocap_pos[:] = d.mocap_pos + mocap[:, :3]
        d.mocap_quat[:] = d.mocap_quat + mocap[:, 3:]
        mj.mj_step(m, d, nstep=raw.n_substeps)
        if raw.block_gripper:  # MujocoFetchEnv._step_callback
            d.qpos[self._fingers[0]] = 0.0
            d.qpos[self._fingers[1]] = 0.0
            mj.mj_forward(m, d)
        # MujocoFetchEnv.generate_mujoco_observations + BaseFetchEnv._get_obs
        dt = self._dt
        grip_pos = d.site_xpos[self._grip]
        mj.mj_jacSite(m, d, self._jacp, None, self._grip)
        grip_velp = (self._jacp @ d.qvel) * dt
        gripper_state = d.qpos[self._grip_qpos]
        gripper_vel = d.qvel[self._grip_qvel] * dt
        if self._obj >= 0:
            # gymnasium-robotics only where an env is built
            from gymnasium_robotics.utils.rotations import mat2euler

            object_pos = d.site_xpos[self._obj]
            object_rot = mat2euler(d.site_xmat[self._obj].reshape(3, 3))
            mj.mj_jacSite(m, d, self._jacp, self._jacr, self._obj)
            object_velp = (self._jacp @ d.qvel) * dt
            object_velr = (self._jacr @ d.qvel) * dt
            object_rel_pos = object_pos - grip_pos
            object_velp -= grip_velp
            ag = object_pos.copy()
            obs = np.concatenate([grip_pos, object_pos, object_rel_pos, gripper_state, object_rot,
                                  object_velp, object_velr, grip_velp, gripper_vel])
        else:
            ag = grip_pos.copy()
            obs = np.concatenate([grip_pos, gripper_state, grip_velp, gripper_vel])
        dist = np.linalg.norm(ag - raw.goal, axis=-1)
        success = dist < raw.distance_threshold
        reward = -(dist > raw.distance_threshold).astype(np.float32) if raw.reward_type == "sparse" else -dist
        return obs, ag, reward, success

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
        """The env's sparse reward, vectorised over leading axes (float32, -1 or 0)."""
        return np.asarray(self.raw.compute_reward(achieved_goal, desired_goal, None), dtype=np.float32)

    # -- RNG state for exact resume ------------------------------------------
    def rng_state(self) -> dict:
        return self.raw.np_random.bit_generator.state

    def set_rng_state(self, state: dict) -> None:
        # Touch np_random first so gymnasium creates it if the env was never reset.
        rng = self.raw.np_random
        rng.bit_generator.state = state

    # -- episodes -------------------------------------------------------------
    def rollout(self, policy: Policy, seed: int | None = None, source: str = "online", episode_id: int = 0) -> Episode:
        """Play one episode of ``max_episode_steps`` with ``policy(obs, ag, g)``."""
        T = self.max_episode_steps
        obs = np.empty((T + 1, self.obs_dim), np.float32)
        ag = np.empty((T + 1, self.goal_dim), np.float32)
        acts = np.empty((T, self.action_dim), np.float32)
        rew = np.empty(T, np.float32)
        succ = np.empty(T, bool)
        obs[0], ag[0], g = self.reset(seed)
        for t in range(T):
            a = np.asarray(policy(obs[t], ag[t], g), np.float32)
            acts[t] = a
            obs[t + 1], ag[t + 1], rew[t], succ[t], _ = self.step(a)
        return Episode(obs=obs, achieved_goal=ag, desired_goal=g, actions=acts, rewards=rew,
                       successes=succ, episode_id=episode_id, source=source)

    def close(self) -> None:
        self._gym.close()


def make_env(env_id: str = ENV_ID, max_episode_steps: int = MAX_EPISODE_STEPS, fast: bool = True) -> FetchEnv:
    """Create a :class:`FetchEnv` (``FetchPickAndPlace-v4`` or ``FetchReach-v4``, ...)."""
    return FetchEnv(env_id, max_episode_steps, fast)
