"""DDPG for goal-conditioned tasks (the algorithm, readable top to bottom).

One gradient step (``DDPG.update``):
  x  = [norm_o(o),  norm_g(g)],  x' = [norm_o(o'), norm_g(g)]
  y  = r + gamma * Q_targ(x', pi_targ(x'))          (no done mask: Fetch
       episodes only end by time limit, as in the HER paper)
  y  = clip(y, -1/(1-gamma), 0)                      (ddpg.clip_target)
  y  = augment_q_target(y, q_bonus, q_mask, beta_q)  (Q-augmentation, after
       the clip so a bonus on an optimal step can lift the target above 0;
       q_mask covers every sample of a signal-carrying step, hindsight-relabelled
       goals included, with augmentation.q_bonus_on_relabelled (the default), and
       only the kept goals without it. augmentation.q_bonus_in_clip: the
       bonus is added before the clip instead, as the reference does)
  L_critic = mean(w * (Q(x, u) - y)^2)               (w: PER IS weights)
  L_actor  = -mean(Q(x, pi(x))) + action_l2 * mean((pi(x)/max_action)^2)
             [+ beta_bc * bc_loss  (conditions bc, advantage_bc: Q-filtered cloning
              of the stored actions the neural signal weights; ``bc_loss``)]
             [- beta_label_model * mean(L(x, pi(x)))  (condition label_model: L is fitted
              to the q column's bonus on kept-goal samples first; ``label_model_step``)]
Then ``soft_update_targets`` (once per update cycle, see the schedule):
  theta_targ <- polyak * theta_targ + (1 - polyak) * theta.
The critic's own weights get no gradient from the actor loss (they are
frozen for that backward pass, which also saves a third of its cost).
"""

from __future__ import annotations

import warnings

import numpy as np
import torch

from neuroloop_nodes.agent.augmentation import augment_q_target
from neuroloop_nodes.agent.config import AugmentationConfig, DDPGConfig
from neuroloop_nodes.agent.cpu import bf16_problem
from neuroloop_nodes.agent.networks import Actor, Critic
from neuroloop_nodes.agent.normaliser import Normaliser
from neuroloop_nodes.agent.replay import Batch
from neuroloop_nodes.defaults import EXPLORATION_NOISE_EPS, EXPLORATION_RANDOM_EPS

__all__ = ["DDPG"]


def numpy_policy(layers: list[tuple[np.ndarray, np.ndarray]], norms: tuple, max_action: float,
                 rng: np.random.Generator | None = None, noise_eps: float = EXPLORATION_NOISE_EPS,
                 random_eps: float = EXPLORATION_RANDOM_EPS):
    """policy(obs, achieved_goal, goal) -> action from numpy actor layers [(W^T, b), ...].

    norms = (obs_mean, obs_std, goal_mean, goal_std, clip). Deterministic when
    rng is None; otherwise Gaussian noise_eps plus random_eps uniform actions.
    Used by the learner's own acting and by remote actors (the sim node), so
    both explore exactly alike.
    """
    om, os_, gm, gs, c = norms
    m, n = max_action, layers[-1][1].shape[0]

    def policy(obs, achieved_goal, goal):
        h = np.concatenate([np.clip((np.asarray(obs, np.float32) - om) / os_, -c, c),
                            np.clip((np.asarray(goal, np.float32) - gm) / gs, -c, c)]).astype(np.float32)
        for i, (w, b) in enumerate(layers):
            h = h @ w + b
            if i < len(layers) - 1:
                np.maximum(h, 0.0, out=h)
        u = (m * np.tanh(h)).astype(np.float32)
        if rng is None:
            return u
        u = np.clip(u + noise_eps * m * rng.standard_normal(n), -m, m)
        random_u = rng.uniform(-m, m, n)  # drawn every step: RNG use independent of the coin
        if rng.random() < random_eps:
            u = random_u
        return u.astype(np.float32)

    return policy


class DDPG:
    def __init__(self, obs_dim: int, goal_dim: int, action_dim: int, max_action: float, cfg: DDPGConfig,
                 aug: AugmentationConfig | None = None, seed: int = 0) -> None:
        self.cfg = cfg
        self.precision, self.precision_reason = cfg.precision, "as configured"
        if cfg.precision in ("bf16", "auto"):
            why = bf16_problem()
            if cfg.precision == "auto":
                self.precision = "fp32" if why else "bf16"
                self.precision_reason = f"auto: {why}" if why else "auto: this CPU multiplies bfloat16 natively"
            elif why is not None:
                warnings.warn(f"parameter 'ddpg.precision' is bf16 but {why}", RuntimeWarning, stacklevel=2)
        self.aug = aug or AugmentationConfig()
        self.obs_dim, self.goal_dim, self.action_dim = obs_dim, goal_dim, action_dim
        self.max_action = float(max_action)
        torch.manual_seed(seed)
        in_dim = obs_dim + goal_dim
        self.actor = Actor(in_dim, action_dim, tuple(cfg.actor_hidden), self.max_action)
        self.critic = Critic(in_dim, action_dim, tuple(cfg.critic_hidden), self.max_action)
        self.actor_target = Actor(in_dim, action_dim, tuple(cfg.actor_hidden), self.max_action)
        self.critic_target = Critic(in_dim, action_dim, tuple(cfg.critic_hidden), self.max_action)
        self.actor_target.load_state_dict(self.actor.state_dict())
        self.critic_target.load_state_dict(self.critic.state_dict())
        for p in (*self.actor_target.parameters(), *self.critic_target.parameters()):
            p.requires_grad_(False)
        # fused: one kernel per parameter group instead of a dozen foreach passes (measured ~8 % of an
        # update at 3x256, batch 256, one thread; benchmarks/bench_learner.py)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.critic_lr, fused=True)
        self.o_norm = Normaliser(obs_dim, cfg.norm_eps, cfg.clip_obs)
        self.g_norm = Normaliser(goal_dim, cfg.norm_eps, cfg.clip_obs)
        self.clip_lo = -1.0 / (1.0 - cfg.gamma)
        self.n_updates = 0
        self.bc_scale = 1.0  # condition bc: the cloning term's share now (augmentation.bc_decay_steps; the learner sets it)
        self.label_model_scale = 1.0  # condition label_model: the pull's share now (label_model_decay_steps; the learner sets it)
        self._np_layers: list | None = None
        # condition label_model only (made after everything else, so no other condition's RNG draws move)
        self.label_model: Critic | None = None
        if self.aug.uses_label_model:
            self.label_model = Critic(in_dim, action_dim, tuple(self.aug.label_model_hidden), self.max_action)
            self.label_model_opt = torch.optim.Adam(self.label_model.parameters(), lr=cfg.critic_lr, fused=True)
        self.label_model_n = 0  # signal-carrying samples the label model has been fitted on
        self.label_model_tally = [0, 0.0, float("nan")]  # pulls, sum of mean L(x, pi), last fit loss (applied.json)

    # -- acting ---------------------------------------------------------------------
    def _input(self, obs, goal) -> torch.Tensor:
        return torch.cat([self.o_norm(torch.as_tensor(obs)), self.g_norm(torch.as_tensor(goal))], dim=-1)

    def _numpy_actor(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The actor's layers as numpy (W^T, b), refreshed after each actor step.

        Acting on one observation per env step is latency-bound: numpy's
        small matmuls skip torch's dispatch and thread pool (about 4x faster).
        """
        if self._np_layers is None:
            self._np_layers = [(m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy())
                               for m in self.actor.net if isinstance(m, torch.nn.Linear)]
        return self._np_layers

    def act(self, obs: np.ndarray, goal: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """Deterministic action, or exploratory (Gaussian noise_eps + random_eps uniform) if rng given."""
        return self.frozen_policy(rng, copy=False)(obs, None, goal)

    def frozen_policy(self, rng: np.random.Generator | None = None, copy: bool = True):
        """policy(obs, achieved_goal, goal) over a copy of the current actor and
        normalisers (unaffected by later updates); explores with rng if given."""
        layers = [(w.copy(), b.copy()) for w, b in self._numpy_actor()] if copy else self._numpy_actor()
        on, gn = self.o_norm, self.g_norm
        om, os_, gm, gs, c = on.mean, on.std, gn.mean, gn.std, on.clip
        if copy:
            om, os_, gm, gs = om.copy(), os_.copy(), gm.copy(), gs.copy()
        return numpy_policy(layers, (om, os_, gm, gs, c), self.max_action, rng, self.cfg.noise_eps, self.cfg.random_eps)

    # -- learning -------------------------------------------------------------------------
    def update(self, batch: Batch, label_batch: Batch | None = None) -> tuple[np.ndarray, dict]:
        """One gradient step on critic and actor (and the label model, on ``label_batch`` if given, else on
        ``batch``'s kept-goal rows); returns (|TD error|, metrics)."""
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.precision == "bf16"):
            return self._update(batch, label_batch)

    def q_target(self, y: torch.Tensor, batch: Batch) -> torch.Tensor:
        """Clip and Q-augment a raw TD target r + gamma Q'(s', pi'(s')) in the configured order."""
        aug = self.aug if self.aug.uses_q else None
        if aug is not None and aug.q_bonus_in_clip:
            y = augment_q_target(y, torch.as_tensor(batch.q_bonus), torch.as_tensor(batch.q_mask), aug.beta_q)
        if self.cfg.clip_target:
            y = torch.clamp(y, self.clip_lo, 0.0)
        if aug is not None and not aug.q_bonus_in_clip:
            y = augment_q_target(y, torch.as_tensor(batch.q_bonus), torch.as_tensor(batch.q_mask), aug.beta_q)
        return y

    @torch.no_grad()
    def td_errors(self, obs: np.ndarray, goal: np.ndarray, action: np.ndarray, next_obs: np.ndarray,
                  reward: np.ndarray) -> np.ndarray:
        """|clip(r + gamma Q'(s', pi'(s'))) - Q(s, a)| per transition, no augmentation
        (the reference's insertion-time priority)."""
        x = self._input(obs, goal)
        x2 = self._input(next_obs, goal)
        y = torch.as_tensor(reward, dtype=torch.float32) + self.cfg.gamma * self.critic_target(x2, self.actor_target(x2))
        if self.cfg.clip_target:
            y = torch.clamp(y, self.clip_lo, 0.0)
        return (y - self.critic(x, torch.as_tensor(action))).abs().numpy().astype(np.float64)

    def _update(self, batch: Batch, label_batch: Batch | None = None) -> tuple[np.ndarray, dict]:
        cfg = self.cfg
        x = self._input(batch.obs, batch.goal)
        x2 = self._input(batch.next_obs, batch.goal)
        u = torch.as_tensor(batch.action)
        r = torch.as_tensor(batch.reward)
        w = torch.as_tensor(batch.weight)
        with torch.no_grad():
            y = r + cfg.gamma * self.critic_target(x2, self.actor_target(x2)).float()
            y = self.q_target(y, batch)
        q = self.critic(x, u).float()
        td = q - y
        critic_loss = (w * td.square()).mean()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()

        for p in self.critic.parameters():
            p.requires_grad_(False)
        pi = self.actor(x)
        pi = pi.float()
        actor_loss = -self.critic(x, pi).float().mean() + cfg.action_l2 * (pi / self.max_action).square().mean()
        if self.aug.uses_bc and self.bc_scale > 0.0:
            actor_loss = actor_loss + self.aug.beta_bc * self.bc_scale * self.bc_loss(x, u, pi, batch)
        extra = {}
        if self.label_model is not None:
            if label_batch is None:
                extra = self.label_model_step(x, u, batch)
            else:
                extra = self.label_model_step(self._input(label_batch.obs, label_batch.goal),
                                              torch.as_tensor(label_batch.action), label_batch)
            if extra["label_model_fitted"] and self.label_model_scale > 0.0:
                for p in self.label_model.parameters():
                    p.requires_grad_(False)
                pull = self.label_model(x, pi).float().mean()
                actor_loss = actor_loss - self.aug.beta_label_model * self.label_model_scale * pull
                extra["label_model_pull"] = pull.item()
                self.label_model_tally[0] += 1
                self.label_model_tally[1] += extra["label_model_pull"]
            if "label_model_loss" in extra:
                self.label_model_tally[2] = extra["label_model_loss"]
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        self._np_layers = None
        for p in self.critic.parameters():
            p.requires_grad_(True)
        if self.label_model is not None:
            for p in self.label_model.parameters():
                p.requires_grad_(True)
        self.n_updates += 1
        td_abs = td.detach().abs().numpy()
        return td_abs, {"critic_loss": critic_loss.item(), "actor_loss": actor_loss.item(), "q_mean": q.detach().mean().item(),
                        **extra}

    def label_model_step(self, x: torch.Tensor, u: torch.Tensor, batch: Batch) -> dict:
        """Why a model of the labels can work where a per-step bonus did not: the regression averages
        each window's noise over many similar steps, and only the label's dependence on the action
        reaches the actor (constant labels of any mean, and shuffled ones, fit a flat model: no pull).

        One least-squares step of the label model L(x, a) on the batch's kept-goal samples that
        carry a signal (the label speaks of the step's own goal, not of a hindsight one). The actor is
        pulled only once the model has seen signal (``label_model_fitted``)."""
        rows = torch.nonzero(torch.as_tensor(batch.q_mask & ~batch.relabelled)).squeeze(1)
        if rows.numel() == 0:
            return {"label_model_fitted": self.label_model_n > 0}
        target = torch.as_tensor(batch.q_bonus)[rows].float()
        loss = (self.label_model(x[rows], u[rows]).float() - target).square().mean()
        self.label_model_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.label_model_opt.step()
        self.label_model_n += int(rows.numel())
        return {"label_model_fitted": True, "label_model_loss": loss.item(), "label_model_rows": int(rows.numel())}

    def bc_loss(self, x: torch.Tensor, u: torch.Tensor, pi: torch.Tensor, batch: Batch) -> torch.Tensor:
        """Behaviour cloning on the samples the neural signal weights (condition bc: the
        demonstrations; advantage_bc: every step with a positive centred bonus): mean over the batch of w * f * |pi - a|^2 / max_action^2, where
        w is the step's cloning weight (the batch's q_bonus column, where q_mask) and f
        the Q-filter 1[Q(s, a) > Q(s, pi(s))] under the critic just updated (ddpg.bc_q_filter)."""
        w = torch.where(torch.as_tensor(batch.q_mask), torch.as_tensor(batch.q_bonus), 0.0)
        rows = torch.nonzero(w > 0).squeeze(1)
        if rows.numel() == 0:
            return pi.sum() * 0.0
        xr, ur, pr, wr = x[rows], u[rows], pi[rows], w[rows]
        if self.aug.bc_q_filter:
            with torch.no_grad():  # only the filter: which demonstrated actions beat the policy's
                better = (self.critic(xr, ur) > self.critic(xr, pr.detach())).float().squeeze(-1)
            wr = wr * better
        err = ((pr - ur) / self.max_action).square().sum(-1)
        return (wr * err).sum() / x.shape[0]

    def label_model_summary(self) -> dict:
        """What the label model applied (applied.json): how many updates it pulled the actor in, the mean
        predicted bonus of the actor's actions over them, its last fit loss; {} without a label model."""
        if self.label_model is None:
            return {}
        n, total, loss = self.label_model_tally
        return {"label_model_samples": self.label_model_n, "label_model_pulls": n,
                "label_model_mean_pull": total / n if n else None,
                "label_model_last_loss": None if loss != loss else loss, "beta_label_model": self.aug.beta_label_model}

    @torch.no_grad()
    def soft_update_targets(self) -> None:
        tau = 1.0 - self.cfg.polyak
        for net, targ in ((self.actor, self.actor_target), (self.critic, self.critic_target)):
            tp = list(targ.parameters())
            torch._foreach_mul_(tp, self.cfg.polyak)
            torch._foreach_add_(tp, list(net.parameters()), alpha=tau)

    # -- normaliser -----------------------------------------------------------------------
    def update_normalisers(self, obs: np.ndarray, goals: np.ndarray) -> None:
        self.o_norm.update(obs)
        self.g_norm.update(goals)

    # -- state --------------------------------------------------------------------------------
    def actor_parameters_flat(self) -> np.ndarray:
        return torch.cat([p.detach().reshape(-1) for p in self.actor.parameters()]).numpy().astype(np.float32)

    def state_dict(self) -> dict:
        return {
            "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
            "actor_target": self.actor_target.state_dict(), "critic_target": self.critic_target.state_dict(),
            "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
            "o_norm": self.o_norm.state_dict(), "g_norm": self.g_norm.state_dict(), "n_updates": self.n_updates,
            **({} if self.label_model is None else {
                "label_model": self.label_model.state_dict(), "label_model_opt": self.label_model_opt.state_dict(),
                "label_model_n": self.label_model_n, "label_model_tally": list(self.label_model_tally)}),
        }

    def load_state_dict(self, d: dict) -> None:
        self.actor.load_state_dict(d["actor"])
        self._np_layers = None
        self.critic.load_state_dict(d["critic"])
        self.actor_target.load_state_dict(d["actor_target"])
        self.critic_target.load_state_dict(d["critic_target"])
        self.actor_opt.load_state_dict(d["actor_opt"])
        self.critic_opt.load_state_dict(d["critic_opt"])
        self.o_norm.load_state_dict(d["o_norm"])
        self.g_norm.load_state_dict(d["g_norm"])
        self.n_updates = int(d["n_updates"])
        if self.label_model is not None:
            if "label_model" not in d:
                raise ValueError("checkpoint has no label model but augmentation.condition is label_model")
            self.label_model.load_state_dict(d["label_model"])
            self.label_model_opt.load_state_dict(d["label_model_opt"])
            self.label_model_n = int(d["label_model_n"])
            self.label_model_tally = list(d["label_model_tally"])
