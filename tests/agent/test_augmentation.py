import numpy as np
import pytest

from neuroloop_nodes.agent import augmentation as A
from neuroloop_nodes.agent.applied import injection_summary
from neuroloop_nodes.agent.config import AugmentationConfig
from neuroloop_nodes.types import Episode, Feedback, Granularity

MU_Q = (1.0, -0.1, -1.0)


def test_ternary_bonus_hand_computed():
    b, m = A.classifier_bonus(np.array([0, 1, 2, -1]), np.array([0.5, 1.0, 0.8, 0.9]), MU_Q, "ternary", "last")
    np.testing.assert_allclose(b, [0.5, -0.1, -0.8, 0.0], rtol=1e-6)
    assert m.tolist() == [True, True, True, False]


def test_binary_uses_first_and_last_entry():
    b, m = A.classifier_bonus(np.array([0, 1]), np.array([1.0, 0.5]), MU_Q, "binary", "last")
    np.testing.assert_allclose(b, [1.0, -0.5])
    with pytest.raises(ValueError, match="binary labels"):
        A.classifier_bonus(np.array([2]), np.array([1.0]), MU_Q, "binary", "last")


def test_regressor_confidence_and_bonus():
    e = np.array([0.0, 0.25, 0.5, 1.0, np.nan])
    np.testing.assert_allclose(A.regressor_confidence(e[:4]), [1.0, 0.5, 0.0, 1.0])
    b, m = A.regressor_bonus(e, MU_Q, "interp")
    # e=0.25 interpolates mu halfway between 1.0 and -0.1 -> 0.45, times c=0.5
    np.testing.assert_allclose(b, [1.0, 0.225, 0.0, -1.0, 0.0], rtol=1e-6)
    assert m.tolist() == [True, True, True, True, False]


def test_augment_formula_n_equals_x_plus_bonus_times_beta():
    x = np.array([-1.0, -1.0, -1.0])
    b = np.array([0.5, -0.5, 0.5], np.float32)
    m = np.array([True, True, False])
    np.testing.assert_allclose(A.augment_reward(x, b, m, beta=2.0), [-1.0, -3.0, -1.0])
    np.testing.assert_allclose(A.augment_q_target(np.array([-3.0, -3.0, -3.0]), b, m, 1.0), [-2.5, -3.5, -3.0])


def test_augment_q_target_torch():
    import torch

    y = A.augment_q_target(torch.tensor([-1.0, -1.0]), torch.tensor([1.0, 1.0]), torch.tensor([True, False]), 0.5)
    assert y.tolist() == [0.0, -1.0]


def test_priority_stays_positive_and_penalty_never_boosts():
    p = np.array([0.5, 0.5, 0.5, 0.5])
    b = np.array([1.0, -0.1, -1.0, -5.0])
    out = A.augment_priority(p, b, np.ones(4, bool), beta=1.0, floor=1e-3)
    np.testing.assert_allclose(out, [1.5, 0.4, 1e-3, 1e-3])
    assert np.all(out > 0)
    # |.| of the reference would make the -5 penalty a boost of 4.5: never here
    assert np.all(out[b < 0] <= p[b < 0])
    # monotone in the bonus
    bs = np.linspace(-3, 3, 61)
    ps = A.augment_priority(np.full(61, 0.7), bs, np.ones(61, bool))
    assert np.all(np.diff(ps) >= 0)


def _ep(T=4):
    return Episode(obs=np.zeros((T + 1, 25), np.float32), achieved_goal=np.zeros((T + 1, 3), np.float32),
                   desired_goal=np.zeros(3, np.float32), actions=np.zeros((T, 4), np.float32),
                   rewards=-np.ones(T, np.float32), successes=np.zeros(T, bool),
                   labels={"ternary": np.array([0, 1, 2, 0]), "continuous": np.array([0, 0.5, 1, 0.25], np.float32)})


def test_label_controls():
    fb = Feedback(Granularity.TERNARY, np.array([0, 1, 2, -1]), np.array([0.9, 0.8, 0.7, 0.6], np.float32))
    inv = A.invert_feedback(fb)
    assert inv.predicted_class.tolist() == [2, 1, 0, -1]
    orc = A.oracle_feedback(_ep(), "ternary")
    assert orc.predicted_class.tolist() == [0, 1, 2, 0] and np.all(orc.confidence == 1)
    with pytest.raises(ValueError, match="labels\\['binary'\\]"):
        A.oracle_feedback(_ep(), "binary")
    sh = A.shuffle_feedback([fb, fb], np.random.default_rng(0))
    allc = np.concatenate([s.predicted_class for s in sh])
    assert sorted(allc[allc >= 0].tolist()) == [0, 0, 1, 1, 2, 2]
    assert sh[0].predicted_class[3] == -1 and sh[1].predicted_class[3] == -1


def test_prepare_conditions_and_constant_control():
    fb = Feedback(Granularity.TERNARY, np.array([0, 1, 2, -1]), np.array([1.0, 1.0, 0.5, 1.0], np.float32))
    demos = [(_ep(), fb)]
    rng = np.random.default_rng(0)
    base = A.prepare_demonstrations(demos, AugmentationConfig(condition="baseline"), rng)[0]
    assert not base.mask.any() and not base.bonus.any()
    q = A.prepare_demonstrations(demos, AugmentationConfig(condition="q_augmentation"), rng)[0]
    np.testing.assert_allclose(q.bonus[:, 2], [1.0, -0.1, -0.5, 0.0], rtol=1e-6)
    assert q.mask[:, 2].tolist() == [True, True, True, False] and not q.mask[:, :2].any()
    al = A.prepare_demonstrations(demos, AugmentationConfig(condition="all"), rng)[0]
    np.testing.assert_allclose(al.bonus[:, 0], [0.0, -0.5, -0.5, 0.0], rtol=1e-6)
    const = A.prepare_demonstrations(demos, AugmentationConfig(condition="all", labels="constant"), rng)[0]
    np.testing.assert_allclose(const.bonus[:3], np.repeat(al.bonus[:3].mean(axis=0, keepdims=True), 3, 0), rtol=1e-6)
    assert np.all(const.bonus[3] == 0)
    orc = A.prepare_demonstrations(demos, AugmentationConfig(condition="q_augmentation", labels="oracle"), rng)[0]
    np.testing.assert_allclose(orc.bonus[:, 2], [1.0, -0.1, -1.0, 1.0], rtol=1e-6)
    with pytest.raises(ValueError, match="feedback has 3 steps"):
        bad = Feedback(Granularity.TERNARY, np.array([0, 1, 2]), np.ones(3, np.float32))
        A.prepare_demonstrations([(_ep(), bad)], AugmentationConfig(condition="all"), rng)


def _binary_demo(classes, conf, true):
    T = len(classes)
    ep = _ep(T) if T == 4 else None
    ep.labels = {"binary": np.asarray(true, np.int64)}
    return ep, Feedback(Granularity.BINARY, np.asarray(classes), np.asarray(conf, np.float32))


def test_centre_subtracts_the_mean_so_constant_adds_exactly_nothing():
    demos = [_binary_demo([0, 1, 0, -1], [1.0, 0.5, 0.8, 1.0], [0, 1, 1, 0]),
             _binary_demo([1, 1, 0, 0], [1.0, 1.0, 0.6, 0.5], [1, 1, 0, 0])]
    rng = np.random.default_rng(0)
    raw = A.prepare_demonstrations(demos, AugmentationConfig(condition="q_augmentation"), rng)
    cen = A.prepare_demonstrations(demos, AugmentationConfig(condition="q_augmentation", centre=True), rng)
    # paper mapping "index": mu_q[0] = 1 for optimal, mu_q[1] = -0.1 for not optimal, times confidence
    b = np.array([1.0, -0.05, 0.8, 1.0 * -0.1, -0.1, 0.6, 0.5])  # the 7 signal-carrying steps
    np.testing.assert_allclose(np.concatenate([p.bonus[p.mask[:, 2], 2] for p in raw]), b, rtol=1e-6)
    np.testing.assert_allclose(np.concatenate([p.bonus[p.mask[:, 2], 2] for p in cen]), b - b.mean(), rtol=1e-5, atol=1e-6)
    assert cen[0].bonus[3, 2] == 0 and not cen[0].mask[3, 2]  # no signal stays no signal
    np.testing.assert_allclose(cen[0].centred_by[2], b.mean(), rtol=1e-6)
    const = A.prepare_demonstrations(demos, AugmentationConfig(condition="q_augmentation", labels="constant",
                                                               centre=True), rng)
    assert all(np.all(p.bonus == 0) for p in const)  # the mean-matched control, centred, is Baseline's 0


def test_confidence_gate_removes_the_signal_of_unsure_steps():
    demos = [_binary_demo([0, 1, 0, 1], [0.9, 0.55, 0.6, 0.8], [0, 1, 1, 0])]
    g = A.prepare_demonstrations(demos, AugmentationConfig(condition="q_augmentation", confidence_gate=0.7),
                                 np.random.default_rng(0))[0]
    assert g.mask[:, 2].tolist() == [True, False, False, True]
    np.testing.assert_allclose(g.bonus[:, 2], [0.9, 0.0, 0.0, -0.08], rtol=1e-6)


def test_bc_weights_sit_in_the_actor_critic_column_and_change_no_q_target():
    demos = [_binary_demo([0, 1, 0, -1], [0.9, 0.7, 0.6, 1.0], [0, 1, 1, 0])]
    cfg = AugmentationConfig(condition="bc")
    assert cfg.uses_bc and not cfg.uses_q
    p = A.prepare_demonstrations(demos, cfg, np.random.default_rng(0))[0]
    # w = c * mu_bc[y], mu_bc = (1, 0, 0): clone the steps decoded optimal, by their confidence
    np.testing.assert_allclose(p.bonus[:, 2], [0.9, 0.0, 0.6, 0.0], rtol=1e-6)
    assert p.mask[:, 2].tolist() == [True, True, True, False] and not p.mask[:, :2].any()
    from neuroloop_nodes.agent.config import ConfigError

    with pytest.raises(ConfigError, match="augmentation.centre"):
        AugmentationConfig(condition="bc", centre=True)
    with pytest.raises(ConfigError, match="augmentation.mu_bc"):
        AugmentationConfig(condition="bc", mu_bc=(1.0, -1.0))


def test_advantage_bc_weights_are_the_centred_q_bonus_and_change_no_q_target():
    demos = [_binary_demo([0, 1, 0, -1], [0.9, 0.7, 0.6, 1.0], [0, 1, 1, 0])]
    cfg = AugmentationConfig(condition="advantage_bc", centre=True)  # centring allowed: the weight's sign is the point
    assert cfg.uses_bc and not cfg.uses_q and cfg.bc_weights == cfg.mu_q
    p = A.prepare_demonstrations(demos, cfg, np.random.default_rng(0))[0]
    q = A.prepare_demonstrations(demos, AugmentationConfig(condition="q_augmentation", centre=True),
                                 np.random.default_rng(0))[0]
    np.testing.assert_array_equal(p.bonus, q.bonus)  # the same numbers as the Q bonus, used as a cloning weight
    np.testing.assert_array_equal(p.mask, q.mask)
    assert (p.bonus[p.mask[:, 2], 2] > 0).any() and (p.bonus[p.mask[:, 2], 2] < 0).any()
    assert "mean_bonus_q" in injection_summary([p], cfg)


def test_injection_summary_balanced_accuracy_and_mean_bonus():
    demos = [_binary_demo([0, 1, 0, -1], [1.0, 0.5, 0.8, 1.0], [0, 1, 1, 0]),
             _binary_demo([1, 1, 0, 0], [1.0, 1.0, 0.6, 0.5], [1, 1, 0, 0])]
    rng = np.random.default_rng(0)
    cfg = AugmentationConfig(condition="q_augmentation")
    s = injection_summary(A.prepare_demonstrations(demos, cfg, rng), cfg)
    # signal-carrying steps: true [0,1,1,1,1,0,0], decoded [0,1,0,1,1,0,0]: recall 3/3 and 3/4
    assert s["label_balanced_accuracy"] == pytest.approx((1.0 + 0.75) / 2)
    assert s["mean_bonus_q"] == pytest.approx(np.mean([1.0, -0.05, 0.8, -0.1, -0.1, 0.6, 0.5]), rel=1e-6)
    assert s["mean_bonus"] == s["mean_bonus_q"] and s["steps"] == 8
    cfg = AugmentationConfig(condition="q_augmentation", labels="oracle")
    assert injection_summary(A.prepare_demonstrations(demos, cfg, rng), cfg)["label_balanced_accuracy"] == 1.0
    cfg = AugmentationConfig(condition="q_augmentation", labels="constant")
    s = injection_summary(A.prepare_demonstrations(demos, cfg, rng), cfg)
    assert s["label_balanced_accuracy"] == 0.5  # one signal for every step tells nothing apart
    cfg = AugmentationConfig(condition="baseline")
    s = injection_summary(A.prepare_demonstrations(demos, cfg, rng), cfg)
    assert s["mean_bonus"] == 0.0 and np.isnan(s["label_balanced_accuracy"])
