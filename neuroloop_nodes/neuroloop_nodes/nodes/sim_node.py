"""Sim / robot node: MuJoCo Fetch Pick-and-Place acting with the latest policy.

The actor side of an actor-learner split: it runs exploratory episodes with the newest
PolicyWeights, publishes each as one Episode message, serves deterministic evaluations on request
(Evaluate service), publishes joint states and the object's and goal's poses (``scene_poses``, a
PoseArray: [object, goal] in frame ``world``) for visualisation and, optionally, /clock so the
graph can run on sim time. A real robot node would offer the same topics and service.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile
from geometry_msgs.msg import Pose, PoseArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from neuroloop_msgs.msg import Episode, LearnerStatus, PolicyWeights
from neuroloop_msgs.srv import Evaluate
from neuroloop_nodes.agent.policy_evaluation import evaluate
from neuroloop_nodes.nodes.common import declare_config, run_node
from neuroloop_nodes.nodes.convert import MessageError, episode_to_msg, msg_to_actor_state
from neuroloop_nodes.nodes.qos import (LATCHED, SERVICE_EVALUATE, TOPIC_EPISODES, TOPIC_JOINTS, TOPIC_SCENE_POSES,
                                       TOPIC_STATUS, TOPIC_WEIGHTS, TRAINING_DATA, VISUALISATION)
from neuroloop_nodes.sim.fetch import make_env
from neuroloop_nodes.sim.scene import joint_layout, object_and_goal, object_body
from neuroloop_nodes.sim.sim_config import SimNodeConfig


class SimNode(Node):
    def __init__(self) -> None:
        super().__init__("sim")
        self.config = c = declare_config(self, SimNodeConfig)
        # lazy: torch (about a second to import) only where a network runs
        import torch
        from neuroloop_nodes.agent.learner import actor_from_state

        torch.set_grad_enabled(False)  # an actor only
        self._actor_from_state = actor_from_state
        self.env = make_env(c.env_id, c.max_episode_steps)
        self.eval_env = make_env(c.env_id, c.max_episode_steps)  # own env, own RNG: evaluation never perturbs training
        # sim 0 keeps the single-sim stream; the others draw independent ones from (seed, index)
        self.rng = np.random.default_rng(c.seed if c.sim_index == 0 else [c.seed, c.sim_index])
        self.policy = None
        self.policy_version = -1
        self.n_published = 0  # this sim's episodes; their ids interleave with the other sims'
        self.episode_id = c.sim_index
        self.total_steps, self.rejected, self.acked_episode = 0, 0, -1
        self.episodes_pub = self.create_publisher(Episode, TOPIC_EPISODES, TRAINING_DATA)
        self.joints_pub = self.create_publisher(JointState, TOPIC_JOINTS, VISUALISATION)
        self.poses_pub = self.create_publisher(PoseArray, TOPIC_SCENE_POSES, VISUALISATION)
        self.clock_pub = self.create_publisher(Clock, "/clock", QoSProfile(depth=10)) if c.publish_clock else None
        self.create_subscription(PolicyWeights, TOPIC_WEIGHTS, self.weights_callback, LATCHED)
        if c.sim_index == 0:
            self.create_service(Evaluate, SERVICE_EVALUATE, self.evaluate_callback)
        self.learner_episodes = 0
        self.learner_base: int | None = None
        if c.max_inflight_episodes:
            self.create_subscription(LearnerStatus, TOPIC_STATUS, self.status_callback, LATCHED)
        self._joint_names, self._joint_qpos = joint_layout(self.env.raw.model)
        self._object_body = object_body(self.env.raw.model)  # once: the poses go out every few steps
        self.timer = self.create_timer(0.0, self.episode_callback)
        self.t_start = time.monotonic()
        self.get_logger().info(f"ready: {c.env_id}, seed {c.seed}, sim {c.sim_index + 1} of {c.n_sims}, "
                               f"{'waiting for policy weights' if c.wait_for_weights else 'acting at once'}")

    # -- inputs ------------------------------------------------------------------------------
    def weights_callback(self, msg: PolicyWeights) -> None:
        try:
            state = msg_to_actor_state(msg)
            if (state.obs_dim, state.goal_dim, state.action_dim) != (self.env.obs_dim, self.env.goal_dim, self.env.action_dim):
                raise MessageError(f"PolicyWeights v{msg.version}: dims {(state.obs_dim, state.goal_dim, state.action_dim)} "
                                   f"do not fit {self.config.env_id}")
        except MessageError as exc:
            self.rejected += 1
            self.get_logger().error(f"rejected policy weights: {exc}")
            return
        c = self.config
        self.policy = self._actor_from_state(state)  # deterministic, for evaluations
        self.explore_policy = self._actor_from_state(state, self.rng, c.noise_eps, c.random_eps)
        self.policy_version = state.version
        self._wake()

    def _wake(self) -> None:  # only these two callbacks can end an idle spell (episode_callback)
        if self.timer.is_canceled():
            self.timer.reset()

    def status_callback(self, msg: LearnerStatus) -> None:
        self.learner_episodes = int(msg.episodes)
        if self.learner_base is None:  # what the learner had learned before this sim started (a restart)
            self.learner_base = self.learner_episodes
        self._wake()

    def inflight(self) -> int:
        """Episodes this sim published that the learner has not learned from yet (flow control).

        Counted from this sim's own start: after a sim restart the learner's episode count includes
        the earlier sim's episodes, and this sim's ids start from 0 again. With several sims the
        learner's count is shared; each sim takes its share of it."""
        if self.learner_base is None:
            return self.n_published  # no status yet
        return self.n_published - max(0, self.learner_episodes - self.learner_base) // self.config.n_sims

    def evaluate_callback(self, request, response):
        response.policy_version = max(self.policy_version, 0)
        if self.policy is None:
            response.accepted, response.message = False, "no policy received yet"
            return response
        if request.policy_version and request.policy_version > self.policy_version:
            response.accepted = False
            response.message = f"policy version {request.policy_version} not received yet (have {self.policy_version})"
            return response
        n = int(request.n_episodes) or self.config.eval_episodes
        seed = int(request.seed) or self.config.eval_seed
        res = evaluate(self.policy, self.eval_env, n, seed)
        response.accepted, response.n_episodes = True, n
        response.success_rate, response.mean_return = float(res.success_rate), float(res.mean_return)
        response.message = f"{n} deterministic episodes from seed {seed}"
        return response

    # -- acting ----------------------------------------------------------------------------------
    def _explore(self, obs, ag, g):
        if self.policy is None:  # no weights yet (wait_for_weights: false): uniformly random actions
            m = self.env.max_action
            return self.rng.uniform(-m, m, self.env.action_dim).astype(np.float32)
        return self.explore_policy(obs, ag, g)

    def _after_step(self) -> None:
        self.total_steps += 1
        c = self.config
        if self.clock_pub is not None and self.total_steps % c.clock_every_steps == 0:
            t = self.total_steps * self.env.raw.dt
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = int(t), int((t % 1.0) * 1e9)
            self.clock_pub.publish(msg)
        if c.joint_state_every_steps and self.total_steps % c.joint_state_every_steps == 0:
            js = JointState()
            js.header.stamp = self.get_clock().now().to_msg()
            js.name = self._joint_names
            js.position = [float(v) for v in self.env.raw.data.qpos[self._joint_qpos]]
            self.joints_pub.publish(js)
            self._publish_scene_poses(js.header.stamp)

    def _publish_scene_poses(self, stamp) -> None:
        msg = PoseArray()
        msg.header.stamp, msg.header.frame_id = stamp, "world"
        for (x, y, z), (qw, qx, qy, qz) in object_and_goal(self.env.raw, self._object_body):
            pose = Pose()
            pose.position.x, pose.position.y, pose.position.z = x, y, z
            pose.orientation.w, pose.orientation.x, pose.orientation.y, pose.orientation.z = qw, qx, qy, qz
            msg.poses.append(pose)
        self.poses_pub.publish(msg)

    def episode_callback(self) -> None:
        c = self.config
        idle = ((c.wait_for_weights and self.policy is None)
                or (c.max_episodes and self.n_published >= c.max_episodes)
                # flow control: the learner is behind; DDS would otherwise drop old episodes
                or (c.max_inflight_episodes and self.inflight() >= c.max_inflight_episodes))
        if idle:
            self.timer.cancel()  # until weights or a status arrive (_wake); polling spun idle sims at 200 Hz
            return
        policy = self._explore
        seed = int(self.rng.integers(2**31 - 1))
        stamps: list[float] = []
        clock = self.get_clock()

        def stepping_policy(o, ag, g):
            a = policy(o, ag, g)
            stamps.append(clock.now().nanoseconds * 1e-9)  # the loop clock as the action is taken (live windows match it)
            self._after_step()
            return a

        ep = self.env.rollout(stepping_policy, seed=seed, source="online", episode_id=self.episode_id)
        ep.step_times = np.asarray(stamps, np.float64)
        msg = episode_to_msg(ep, Episode, stamp=self.get_clock().now().to_msg(),
                             policy_version=max(self.policy_version, 0))
        self.episodes_pub.publish(msg)
        self.n_published += 1
        self.episode_id = c.sim_index + c.n_sims * self.n_published
        if self.n_published % 200 == 0:
            rate = self.total_steps / (time.monotonic() - self.t_start)
            self.get_logger().info(f"{self.n_published} episodes, {self.total_steps} steps ({rate:.0f} steps/s), "
                                   f"policy v{self.policy_version}")

    def close(self) -> None:
        self.env.close()
        self.eval_env.close()


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(SimNode, args))


if __name__ == "__main__":
    main()
