"""DDPG by hand: the TD target (gamma, clip, where the Q bonus enters), the losses, the soft target
update, the normaliser, exploration, and the bf16 capability check (detection mocked)."""

import warnings

import numpy as np
import pytest
import torch

from neuroloop_nodes.agent import cpu
from neuroloop_nodes.agent.config import AugmentationConfig, DDPGConfig
from neuroloop_nodes.agent.ddpg import DDPG, numpy_policy
from neuroloop_nodes.agent.normaliser import Normaliser
from neuroloop_nodes.agent.replay import Batch

OBS, GOAL, ACT = 3, 2, 2


def make(gamma=0.9, clip=True, condition="baseline", in_clip=False, beta_q=1.0, **kw):
    cfg = DDPGConfig.from_dict(dict(actor_hidden=[4], critic_hidden=[4], gamma=gamma, clip_target=clip, **kw))
    aug = AugmentationConfig.from_dict(dict(condition=condition, q_bonus_in_clip=in_clip, beta_q=beta_q))
    return DDPG(OBS, GOAL, ACT, 1.0, cfg, aug, seed=0)


def constant(critic, value):
    """Make a critic output ``value`` for every input: last layer weights 0, bias = value."""
    last = critic.net[-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.fill_(value)


def batch(reward, q_bonus=None, q_mask=None, weight=None):
    n = len(reward)
    rng = np.random.default_rng(0)
    f = lambda *s: rng.normal(size=s).astype(np.float32)  # noqa: E731
    return Batch(obs=f(n, OBS), goal=f(n, GOAL), action=np.clip(f(n, ACT), -1, 1), reward=np.asarray(reward, np.float32),
                 next_obs=f(n, OBS), weight=np.ones(n, np.float32) if weight is None else np.asarray(weight, np.float32),
                 index=np.arange(n), relabelled=np.zeros(n, bool),
                 q_bonus=np.zeros(n, np.float32) if q_bonus is None else np.asarray(q_bonus, np.float32),
                 q_mask=np.zeros(n, bool) if q_mask is None else np.asarray(q_mask, bool),
                 next_goal_reached=np.zeros(n, bool))


def test_td_target_gamma_and_clip_by_hand():
    d = make(gamma=0.9)  # clip to [-1/(1-0.9), 0] = [-10, 0]
    constant(d.critic_target, -4.0)  # Q'(s', pi'(s')) = -4 everywhere
    constant(d.critic, -2.0)  # Q(s, a) = -2 before the step
    td, m = d.update(batch([-1.0, -1.0, 0.0]))
    y = np.array([-1 + 0.9 * -4, -1 + 0.9 * -4, 0 + 0.9 * -4])  # -4.6, -4.6, -3.6: inside the clip
    np.testing.assert_allclose(td, np.abs(-2.0 - y), rtol=1e-6)
    assert m["critic_loss"] == pytest.approx(np.mean((-2.0 - y) ** 2), rel=1e-6)
    assert m["q_mean"] == pytest.approx(-2.0)
    # gamma matters: the same batch with gamma 0.5 (clip [-2, 0])
    d = make(gamma=0.5)
    constant(d.critic_target, -1.0)
    constant(d.critic, 0.0)
    td, _ = d.update(batch([-1.0, 0.0]))
    np.testing.assert_allclose(td, [1.5, 0.5], rtol=1e-6)  # y = -1.5, -0.5


def test_clip_bounds_the_target_and_can_be_switched_off():
    d = make(gamma=0.9)
    constant(d.critic_target, -20.0)  # y = -1 - 18 = -19 -> clipped to -10
    constant(d.critic, 0.0)
    np.testing.assert_allclose(d.update(batch([-1.0]))[0], [10.0], rtol=1e-6)
    d = make(gamma=0.9)
    constant(d.critic_target, 5.0)  # y = 4.5 -> clipped to 0
    constant(d.critic, 0.0)
    np.testing.assert_allclose(d.update(batch([0.0]))[0], [0.0], atol=1e-7)
    d = make(gamma=0.9, clip=False)
    constant(d.critic_target, -20.0)
    constant(d.critic, 0.0)
    np.testing.assert_allclose(d.update(batch([-1.0]))[0], [19.0], rtol=1e-6)


def test_q_bonus_after_the_clip_on_exactly_the_masked_transitions():
    d = make(gamma=0.9, condition="q_augmentation", beta_q=1.0)
    constant(d.critic_target, 0.0)  # y = r
    constant(d.critic, 0.0)
    # y = 0 (at the clip's top): a +1 bonus after the clip lifts it to 1; masked-out rows keep y
    td, _ = d.update(batch([0.0, 0.0, -1.0, -1.0], q_bonus=[1.0, 1.0, -0.1, -0.1], q_mask=[True, False, True, False]))
    np.testing.assert_allclose(td, [1.0, 0.0, 1.1, 1.0], rtol=1e-6)
    # before the clip (the reference): the +1 on y = 0 is clipped away
    d = make(gamma=0.9, condition="q_augmentation", in_clip=True)
    constant(d.critic_target, 0.0)
    constant(d.critic, 0.0)
    td, _ = d.update(batch([0.0, -1.0], q_bonus=[1.0, -0.1], q_mask=[True, True]))
    np.testing.assert_allclose(td, [0.0, 1.1], rtol=1e-6)
    # beta_q scales (y + b)
    d = make(gamma=0.9, condition="q_augmentation", beta_q=2.0)
    constant(d.critic_target, 0.0)
    constant(d.critic, 0.0)
    np.testing.assert_allclose(d.update(batch([-1.0], q_bonus=[0.5], q_mask=[True]))[0], [1.0], rtol=1e-6)
    # conditions without Q augmentation ignore the bonus even where masked
    d = make(gamma=0.9, condition="reward")
    constant(d.critic_target, 0.0)
    constant(d.critic, 0.0)
    np.testing.assert_allclose(d.update(batch([-1.0], q_bonus=[5.0], q_mask=[True]))[0], [1.0], rtol=1e-6)


def test_importance_weights_scale_the_critic_loss():
    d = make(gamma=0.9)
    constant(d.critic_target, 0.0)
    constant(d.critic, 0.0)
    _, m = d.update(batch([-1.0, -2.0], weight=[1.0, 0.25]))
    assert m["critic_loss"] == pytest.approx((1.0 * 1 + 0.25 * 4) / 2, rel=1e-6)


def test_one_step_moves_the_critic_towards_the_target_and_leaves_targets_alone():
    d = make(gamma=0.9, critic_lr=1e-2)
    constant(d.critic_target, -4.0)
    b = batch([-1.0] * 8)
    targ_before = [p.clone() for p in d.critic_target.parameters()]
    td0, _ = d.update(b)
    td1, _ = d.update(b)
    assert td1.mean() < td0.mean()
    assert all(torch.equal(a, p) for a, p in zip(targ_before, d.critic_target.parameters()))
    assert d.n_updates == 2


def test_soft_target_update_is_polyak_averaging():
    d = make(polyak=0.9)
    with torch.no_grad():
        for p in d.actor.parameters():
            p.add_(1.0)
        for p in d.critic.parameters():
            p.mul_(3.0)
    pairs = [(d.actor_target, d.actor), (d.critic_target, d.critic)]
    before = [[(t.clone(), o.clone()) for t, o in zip(targ.parameters(), net.parameters())] for targ, net in pairs]
    d.soft_update_targets()
    for (targ, _), old in zip(pairs, before):
        for t, (old_t, online) in zip(targ.parameters(), old):
            torch.testing.assert_close(t, 0.9 * old_t + 0.1 * online)
    d = make(polyak=1.0)  # polyak 1: targets never move
    t0 = [p.clone() for p in d.actor_target.parameters()]
    with torch.no_grad():
        for p in d.actor.parameters():
            p.add_(1.0)
    d.soft_update_targets()
    assert all(torch.equal(a, b) for a, b in zip(t0, d.actor_target.parameters()))


def test_normaliser_statistics_eps_and_clip():
    rng = np.random.default_rng(0)
    n = Normaliser(3, eps=0.01, clip=5.0)
    a, b = rng.normal(2.0, 3.0, (100, 3)), rng.normal(-1.0, 0.5, (50, 3))
    n.update(a)
    n.update(b)
    both = np.concatenate([a, b])
    np.testing.assert_allclose(n.mean, both.mean(0), rtol=1e-5)
    np.testing.assert_allclose(n.std, both.std(0), rtol=1e-4)  # population std over everything seen
    x = both[:4]
    np.testing.assert_allclose(n(x), np.clip((x - both.mean(0)) / both.std(0), -5, 5), rtol=1e-4, atol=1e-5)
    assert np.all(n(np.full(3, 1e6)) == 5.0) and np.all(n(np.full(3, -1e6)) == -5.0)
    torch.testing.assert_close(n(torch.as_tensor(x, dtype=torch.float32)), torch.as_tensor(n(x)))
    c = Normaliser(2, eps=0.01)
    c.update(np.ones((10, 2)))  # constant input: std floored at eps, not 0
    np.testing.assert_allclose(c.std, 0.01, rtol=1e-6)
    r = Normaliser(3)
    r.load_state_dict(n.state_dict())
    np.testing.assert_array_equal(r.mean, n.mean)
    with pytest.raises(ValueError, match="size"):
        Normaliser(4).load_state_dict(n.state_dict())


def _policy(noise_eps, random_eps, rng, bias=0.0):
    w = np.zeros((OBS + GOAL, ACT), np.float32)
    layers = [(w, np.full(ACT, bias, np.float32))]
    norms = (np.zeros(OBS, np.float32), np.ones(OBS, np.float32), np.zeros(GOAL, np.float32),
             np.ones(GOAL, np.float32), 5.0)
    return numpy_policy(layers, norms, 2.0, rng, noise_eps, random_eps)


def test_exploration_noise_and_random_actions():
    obs, goal = np.zeros(OBS), np.zeros(GOAL)
    det = _policy(0.2, 0.3, None, bias=0.5)(obs, None, goal)
    np.testing.assert_allclose(det, 2.0 * np.tanh(0.5), rtol=1e-6)  # no rng: deterministic
    rng = np.random.default_rng(0)
    p = _policy(0.1, 0.0, rng)  # mean action 0: Gaussian noise of std noise_eps * max_action
    u = np.array([p(obs, None, goal) for _ in range(4000)])
    assert u.std() == pytest.approx(0.1 * 2.0, rel=0.05) and abs(u.mean()) < 0.02
    p = _policy(0.0, 1.0, np.random.default_rng(1), bias=0.5)  # always random: uniform on [-2, 2]
    u = np.array([p(obs, None, goal) for _ in range(4000)])
    assert u.min() >= -2.0 and u.max() <= 2.0 and abs(u.mean()) < 0.1 and u.std() == pytest.approx(4 / 12**0.5, rel=0.05)
    p = _policy(0.0, 0.3, np.random.default_rng(2), bias=0.5)  # 30 % random
    u = np.array([p(obs, None, goal) for _ in range(4000)])
    frac_policy = np.mean(np.all(np.isclose(u, 2.0 * np.tanh(0.5)), axis=1))
    assert frac_policy == pytest.approx(0.7, abs=0.03)
    p = _policy(10.0, 0.0, np.random.default_rng(3))  # huge noise: still clipped to max_action
    u = np.array([p(obs, None, goal) for _ in range(200)])
    assert u.min() >= -2.0 and u.max() <= 2.0


def test_bf16_check_parses_cpuinfo_flags(monkeypatch):
    text = "processor\t: 0\nflags\t\t: fpu sse avx2 amx_bf16 amx_tile\n"
    assert cpu.cpu_flags(text) == {"fpu", "sse", "avx2", "amx_bf16", "amx_tile"}
    assert cpu.bf16_problem({"avx2", "amx_bf16"}, "AVX512") is None
    assert cpu.bf16_problem({"avx512f", "avx512_bf16"}, "AVX512") is None
    why = cpu.bf16_problem({"avx2", "fma"}, "AVX2")
    assert "neither AMX nor AVX512-BF16" in why and "AVX2" in why and "23x slower" in why
    assert cpu.cpu_flags("no flags here") is None
    monkeypatch.setattr(cpu, "cpu_flags", lambda cpuinfo=None: None)  # not Linux: unknown, say so
    assert "cannot tell" in cpu.bf16_problem(None, "AVX2")


def test_bf16_without_amx_warns_with_the_reason(monkeypatch):
    monkeypatch.setattr(cpu, "cpu_flags", lambda cpuinfo=None: {"avx2", "fma"})
    monkeypatch.setattr(cpu, "torch_capability", lambda: "AVX2")
    with pytest.warns(RuntimeWarning, match=r"'ddpg.precision' is bf16 but this CPU has neither AMX nor AVX512-BF16"):
        make(precision="bf16")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        make(precision="fp32")  # fp32 never warns
        monkeypatch.setattr(cpu, "cpu_flags", lambda cpuinfo=None: {"avx512f", "amx_bf16"})
        make(precision="bf16")  # an AMX CPU: no warning


def test_a_bf16_update_learns_like_fp32():
    """The bf16 autocast path on any CPU (emulated where not native): same loss direction as fp32."""
    import warnings as w

    with w.catch_warnings():
        w.simplefilter("ignore", RuntimeWarning)  # "emulated" on CPUs without AMX / AVX512-BF16
        a, b = make(precision="fp32"), make(precision="bf16")
    b.critic.load_state_dict(a.critic.state_dict())
    b.actor.load_state_dict(a.actor.state_dict())
    data = batch([-1.0, -1.0, 0.0, -1.0])
    first_a, first_b = a.update(data)[0], b.update(data)[0]
    np.testing.assert_allclose(first_b, first_a, rtol=0.05, atol=0.05)  # bf16 keeps ~3 significant digits
    for _ in range(30):
        last_a, last_b = a.update(data)[0], b.update(data)[0]
    assert np.all(np.isfinite(last_b)) and last_b.mean() < first_b.mean() and last_a.mean() < first_a.mean()


def test_auto_precision_follows_the_cpu(monkeypatch):
    monkeypatch.setattr(cpu, "torch_capability", lambda: "AVX2")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # auto never warns: it picks
        monkeypatch.setattr(cpu, "cpu_flags", lambda cpuinfo=None: {"avx2", "fma"})
        a = make(precision="auto")
        assert a.precision == "fp32" and "neither AMX" in a.precision_reason
        monkeypatch.setattr(cpu, "cpu_flags", lambda cpuinfo=None: {"avx512f", "amx_bf16"})
        b = make(precision="auto")
        assert b.precision == "bf16" and "natively" in b.precision_reason
    assert make(precision="fp32").precision == "fp32"


def test_bc_loss_clones_only_weighted_rows_the_q_filter_lets_through():
    d = make(condition="bc")
    n = 4
    b = batch([-1.0] * n, q_bonus=[1.0, 0.5, 1.0, 0.0], q_mask=[True, True, False, True])
    x = d._input(b.obs, b.goal)
    u = torch.as_tensor(b.action)
    pi = d.actor(x).detach()
    err = ((pi - u) / d.max_action).square().sum(-1)
    constant(d.critic, 0.0)  # Q(s, a) == Q(s, pi): the filter lets nothing through
    assert d.bc_loss(x, u, pi, b).item() == 0.0
    d.aug = AugmentationConfig(condition="bc", bc_q_filter=False)
    # rows 0 and 1 only (row 2 has no signal, row 3 weight 0); mean over the whole batch
    assert d.bc_loss(x, u, pi, b).item() == pytest.approx(((1.0 * err[0] + 0.5 * err[1]) / n).item(), rel=1e-5)
    # the filter: Q(s, a) = sum(a) lets through the rows whose demonstrated action sums higher than pi's
    d.aug = AugmentationConfig(condition="bc")
    d.critic = lambda xx, aa: aa.sum(-1, keepdim=True)
    passed = (u.sum(-1) > pi.sum(-1)).float()
    expect = (1.0 * err[0] * passed[0] + 0.5 * err[1] * passed[1]) / n
    assert d.bc_loss(x, u, pi, b).item() == pytest.approx(expect.item(), rel=1e-5, abs=1e-8)


def _baseline_and_bc(beta_bc=2.0):
    """Twin agents (same seed), one with the unfiltered cloning term, and a batch whose rows all carry weight 1."""
    cfg = DDPGConfig.from_dict(dict(actor_hidden=[4], critic_hidden=[4], gamma=0.9))
    base = DDPG(OBS, GOAL, ACT, 1.0, cfg, AugmentationConfig(condition="baseline"), seed=0)
    bc = DDPG(OBS, GOAL, ACT, 1.0, cfg, AugmentationConfig(condition="bc", bc_q_filter=False, beta_bc=beta_bc), seed=0)
    b = batch([-1.0, -1.0], q_bonus=[1.0, 1.0], q_mask=[True, True])
    return cfg, base, bc, b, base._input(b.obs, b.goal)


def test_bc_condition_adds_the_cloning_term_to_the_actor_loss_only():
    cfg, base, bc, b, x = _baseline_and_bc()
    u = torch.as_tensor(b.action)
    expect = 2.0 * (((base.actor(x).detach() - u) / 1.0).square().sum(-1).mean()).item()
    td0, m0 = base.update(b)
    td1, m1 = bc.update(b)
    np.testing.assert_allclose(td0, td1)  # the critic step is the same: no Q-target change
    assert m1["critic_loss"] == pytest.approx(m0["critic_loss"])
    assert m1["actor_loss"] - m0["actor_loss"] == pytest.approx(expect, rel=1e-4)


def test_advantage_bc_clones_the_positively_weighted_rows_and_leaves_the_critic_step():
    cfg = DDPGConfig.from_dict(dict(actor_hidden=[4], critic_hidden=[4], gamma=0.9))
    base = DDPG(OBS, GOAL, ACT, 1.0, cfg, AugmentationConfig(condition="baseline"), seed=0)
    adv = DDPG(OBS, GOAL, ACT, 1.0, cfg, AugmentationConfig(condition="advantage_bc", bc_q_filter=False), seed=0)
    b = batch([-1.0] * 3, q_bonus=[0.5, -0.5, 0.25], q_mask=[True, True, True])  # a centred weight: one row < 0
    x = base._input(b.obs, b.goal)
    err = ((base.actor(x).detach() - torch.as_tensor(b.action))).square().sum(-1)
    expect = ((0.5 * err[0] + 0.25 * err[2]) / 3).item()  # the row judged worse than usual is not cloned away from
    td0, m0 = base.update(b)
    td1, m1 = adv.update(b)
    np.testing.assert_allclose(td0, td1)  # no Q-target change
    assert m1["actor_loss"] - m0["actor_loss"] == pytest.approx(expect, rel=1e-4)


def test_bc_decay_scales_the_cloning_term_down_to_nothing():
    from types import SimpleNamespace

    from neuroloop_nodes.agent.learner import Learner

    cfg, base, bc, b, x = _baseline_and_bc()
    expect = 2.0 * 0.25 * (((base.actor(x).detach() - torch.as_tensor(b.action))).square().sum(-1).mean()).item()
    bc.bc_scale = 0.25
    _, m0 = base.update(b)
    _, m1 = bc.update(b)
    assert m1["actor_loss"] - m0["actor_loss"] == pytest.approx(expect, rel=1e-4)
    off = DDPG(OBS, GOAL, ACT, 1.0, cfg, AugmentationConfig(condition="bc"), seed=0)
    off.bc_scale = 0.0
    off.bc_loss = lambda *a: (_ for _ in ()).throw(AssertionError("bc_loss computed at scale 0"))
    off.update(b)
    # the learner's schedule: 1 falling linearly to 0 over bc_decay_steps online steps
    fake = lambda n, steps: SimpleNamespace(online_steps=steps,  # noqa: E731
                                            cfg=SimpleNamespace(augmentation=SimpleNamespace(bc_decay_steps=n)))
    assert [Learner.bc_scale.fget(fake(1000, s)) for s in (0, 250, 1000, 5000)] == [1.0, 0.75, 0.0, 0.0]
    assert Learner.bc_scale.fget(fake(0, 10**6)) == 1.0
    with pytest.raises(Exception, match="bc_decay_steps"):
        AugmentationConfig(condition="bc", bc_decay_steps=-1).validate()


def test_cpu_name_says_the_model_and_the_vector_extensions_results_depend_on():
    info = "processor\t: 0\nmodel name\t: AMD EPYC\nflags\t\t: fpu sse avx2 avx512f avx512_bf16\n"
    assert cpu.cpu_name(info) == "AMD EPYC, AVX-512 + BF16"
    assert cpu.cpu_name("model name : Xeon\nflags : avx2 amx_tile\n") == "Xeon, AVX2 + AMX"
    assert cpu.cpu_name("model name : Old\nflags : sse2\n") == "Old, SSE"


def test_cpu_model_tells_apart_two_epyc_generations_with_one_cpu_name():
    zen2 = "model name : AMD EPYC\ncpu family : 23\nmodel : 1\nstepping : 2\nflags : avx2 fma\n"
    zen3 = "model name : AMD EPYC\ncpu family : 25\nmodel : 1\nstepping : 1\nflags : avx2 fma\n"
    assert cpu.cpu_name(zen2) == cpu.cpu_name(zen3) == "AMD EPYC, AVX2"
    assert cpu.cpu_model(zen2) == "AMD EPYC, family 23 model 1 stepping 2"
    assert cpu.cpu_model(zen3) != cpu.cpu_model(zen2)
    # the first processor's block only: the second core's must not overwrite it
    assert cpu.cpu_model(zen3 + "\n" + zen2) == "AMD EPYC, family 25 model 1 stepping 1"
    assert cpu.cpu_model("flags : sse2\n").endswith("family unknown")


def _label_model_pair(beta=1.0):
    cfg = DDPGConfig.from_dict(dict(actor_hidden=[16], critic_hidden=[4], gamma=0.9))
    base = DDPG(OBS, GOAL, ACT, 1.0, cfg, AugmentationConfig(condition="baseline"), seed=0)
    lm = DDPG(OBS, GOAL, ACT, 1.0, cfg, AugmentationConfig(condition="label_model", beta_label_model=beta,
                                                            label_model_hidden=(32,)), seed=0)
    return base, lm


def test_label_model_leaves_the_critic_step_and_fits_only_kept_goal_rows_with_signal():
    base, lm = _label_model_pair()
    b = batch([-1.0] * 4, q_bonus=[0.5, -0.5, 0.25, 9.0], q_mask=[True, True, False, True])
    b.relabelled[:] = [False, False, False, True]  # row 3's label speaks of another goal; row 2 has none
    x = lm._input(b.obs, b.goal)
    pred = lm.label_model(x, torch.as_tensor(b.action)).detach()
    expect = ((pred[:2] - torch.tensor([0.5, -0.5])).square().mean()).item()
    td0, m0 = base.update(b)
    td1, m1 = lm.update(b)
    np.testing.assert_allclose(td0, td1)  # no Q-target change, the same critic step
    assert m1["label_model_loss"] == pytest.approx(expect, rel=1e-5) and m1["label_model_rows"] == 2
    assert lm.label_model_summary()["label_model_pulls"] == 1 and base.label_model_summary() == {}
    # no signal yet: no pull, the actor step is the Baseline's
    base2, lm2 = _label_model_pair()
    _, m2 = lm2.update(batch([-1.0] * 3))
    assert m2["label_model_fitted"] is False and "label_model_pull" not in m2
    assert lm2.label_model_summary()["label_model_pulls"] == 0
    # a batch of its own (label_model_fit own_batch): every signal row of it, none of the update's
    _, lm3 = _label_model_pair()
    own = batch([-1.0] * 5, q_bonus=[0.1, 0.2, 0.3, 0.4, 0.5], q_mask=[True, True, True, False, True])
    _, m3 = lm3.update(batch([-1.0] * 3, q_bonus=[1.0] * 3, q_mask=[True] * 3), own)
    assert m3["label_model_rows"] == 4
    # decayed to nothing (label_model_decay_steps): fitted, but no pull
    lm3.label_model_scale = 0.0
    _, m4 = lm3.update(own)
    assert m4["label_model_fitted"] and "label_model_pull" not in m4
    with pytest.raises(Exception, match="label_model_decay_steps"):
        AugmentationConfig(condition="label_model", label_model_decay_steps=-5).validate()


def test_label_model_pulls_the_actor_towards_the_actions_the_labels_favour_and_a_constant_does_not():
    """Labels = -(distance of the action from a target action): fitted, the model's pull moves the
    actor's actions to the target; a constant label (any mean) fits a flat model and moves nothing."""
    target = np.array([0.6, -0.4], np.float32)

    def train(labels_of, condition="label_model"):
        cfg = DDPGConfig.from_dict(dict(actor_hidden=[16], critic_hidden=[4], gamma=0.9))
        lm = DDPG(OBS, GOAL, ACT, 1.0, cfg, AugmentationConfig(condition=condition, label_model_hidden=(32,)), seed=0)
        constant(lm.critic, -1.0)  # a flat critic that never learns: only the label model can move the actor
        lm.critic_opt = torch.optim.SGD(lm.critic.parameters(), lr=0.0)
        rng = np.random.default_rng(1)
        for _ in range(400):
            b = batch([-1.0] * 64, q_mask=[True] * 64)
            b.obs[:] = rng.normal(size=b.obs.shape)
            b.action[:] = rng.uniform(-1, 1, size=b.action.shape)
            b.q_bonus[:] = labels_of(b.action)
            lm.update(b)
        x = lm._input(rng.normal(size=(256, OBS)).astype(np.float32), rng.normal(size=(256, GOAL)).astype(np.float32))
        return lm.actor(x).detach().numpy().mean(0), lm

    toward = lambda a: -np.linalg.norm(a - target, axis=1)  # noqa: E731
    alone, _ = train(toward, "baseline")  # the action penalty alone (action_l2 1) holds the actions near 0
    pulled, lm = train(toward)
    # towards the target, held short of it by the same action penalty
    assert np.linalg.norm(pulled - target) < 0.3 < 0.6 < np.linalg.norm(alone - target)
    flat, _ = train(lambda a: np.full(len(a), -0.7, np.float32))
    assert np.linalg.norm(flat - alone) < 0.05  # a constant label of any mean: no pull
    state = lm.state_dict()
    _, fresh = _label_model_pair()
    fresh.load_state_dict(state)
    assert fresh.label_model_n == lm.label_model_n and fresh.label_model_tally == lm.label_model_tally
    with pytest.raises(ValueError, match="no label model"):
        fresh.load_state_dict({k: v for k, v in state.items() if not k.startswith("label_model")})
    with pytest.raises(Exception, match="label_model_hidden"):
        AugmentationConfig(condition="label_model", label_model_hidden=()).validate()
