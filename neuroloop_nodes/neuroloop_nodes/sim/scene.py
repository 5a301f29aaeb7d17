"""The Fetch scene for visualisation: the sim node's joint states and object/goal poses
(``joint_layout``, ``object_and_goal``) and, from them, the model posed as Foxglove scene entities
(``Scene``: the viz node draws the robot)."""

from __future__ import annotations

import numpy as np

from neuroloop_nodes.sim.fetch import make_env


def joint_layout(model) -> tuple[list[str], np.ndarray]:
    """(names, qpos addresses) of the model's hinge and slide joints: what the sim publishes as joint states."""
    # MuJoCo only where the simulator runs (it fixes its GL backend when imported)
    import mujoco

    names, adr = [], []
    for j in range(model.njnt):
        if model.jnt_type[j] in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
            names.append(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j))
            adr.append(model.jnt_qposadr[j])
    return names, np.asarray(adr)


def object_body(model) -> int:
    """The object's body id; -1 for a task without one (Reach)."""
    # MuJoCo only where the simulator runs (it fixes its GL backend when imported)
    import mujoco

    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object0")


def object_and_goal(raw, body: int | None = None) -> list[tuple[tuple[float, ...], tuple[float, ...]]]:
    """[(position, quaternion w x y z)] of the object (a task without one, Reach: none) and the goal;
    ``body``: the object's id from ``object_body`` (looked up when not given)."""
    out = []
    body = object_body(raw.model) if body is None else body
    if body >= 0:
        out.append((tuple(float(v) for v in raw.data.xpos[body]), tuple(float(v) for v in raw.data.xquat[body])))
    out.append((tuple(float(v) for v in np.asarray(raw.goal, float)[:3]), (1.0, 0.0, 0.0, 0.0)))
    return out


class Scene:
    """The Fetch model posed from joint states; its geoms as boxes in frame 'world'."""

    def __init__(self, env_id: str) -> None:
        # MuJoCo only where the simulator runs (it fixes its GL backend when imported)
        import mujoco

        self._mj = mujoco
        self.env = make_env(env_id)
        self.env.reset(seed=0)
        m = self.model = self.env.raw.model
        self.data = self.env.raw.data
        self.joint_adr = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j): int(m.jnt_qposadr[j])
                          for j in range(m.njnt)}
        self.object_joint = self.joint_adr.get("object0:joint")
        body = lambda g: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) or "world"  # noqa: E731
        # not the floor plane, not the mocap target's axis markers (drawn at the origin)
        self.geoms = [(g, body(g)) for g in range(m.ngeom)
                      if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE and "mocap" not in body(g)]
        self.goal = None

    def set_joints(self, names, positions) -> None:
        for n, p in zip(names, positions):
            adr = self.joint_adr.get(n)
            if adr is not None:
                self.data.qpos[adr] = float(p)

    def set_object(self, position, euler=None, quat=None) -> None:
        """quat (w, x, y, z), or euler angles as in the Fetch observation."""
        if self.object_joint is None:
            return
        if quat is None:
            # gymnasium-robotics only where an env is built
            from gymnasium_robotics.utils.rotations import euler2quat

            quat = euler2quat(np.asarray(euler, float))
        self.data.qpos[self.object_joint:self.object_joint + 3] = position
        self.data.qpos[self.object_joint + 3:self.object_joint + 7] = quat

    def update(self, stamp_ns: int):
        """A foxglove.SceneUpdate of every geom (and the goal)."""
        # the Foxglove SDK only for the live view
        from foxglove.messages import (Color, CubePrimitive, Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive,
                                       Timestamp, Vector3)

        mj, m, d = self._mj, self.model, self.data
        mj.mj_kinematics(m, d)
        ts = Timestamp(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)
        quat = np.zeros(4)
        by_body: dict[str, list] = {}
        for g, body in self.geoms:
            aabb = m.geom_aabb[g]  # centre and half sizes in the geom's frame
            mj.mju_mat2Quat(quat, d.geom_xmat[g])
            centre = d.geom_xpos[g] + d.geom_xmat[g].reshape(3, 3) @ aabb[:3]
            rgba = m.geom_rgba[g] if m.geom_matid[g] < 0 else m.mat_rgba[m.geom_matid[g]]
            by_body.setdefault(body, []).append(CubePrimitive(
                pose=Pose(position=Vector3(x=float(centre[0]), y=float(centre[1]), z=float(centre[2])),
                          orientation=Quaternion(w=float(quat[0]), x=float(quat[1]), y=float(quat[2]), z=float(quat[3]))),
                size=Vector3(x=float(2 * aabb[3]), y=float(2 * aabb[4]), z=float(2 * aabb[5])),
                color=Color(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(max(rgba[3], 0.3)))))
        entities = [SceneEntity(timestamp=ts, frame_id="world", id=body, cubes=cubes) for body, cubes in by_body.items()]
        if self.goal is not None:
            g = self.goal
            entities.append(SceneEntity(timestamp=ts, frame_id="world", id="goal", spheres=[SpherePrimitive(
                pose=Pose(position=Vector3(x=float(g[0]), y=float(g[1]), z=float(g[2])),
                          orientation=Quaternion(w=1.0)),
                size=Vector3(x=0.05, y=0.05, z=0.05), color=Color(r=1.0, g=0.1, b=0.1, a=0.8))]))
        return SceneUpdate(entities=entities)
