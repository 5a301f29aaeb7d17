import numpy as np
import pytest

from neuroloop_nodes.agent import augmentation as A
from neuroloop_nodes.agent.config import AugmentationConfig
from neuroloop_nodes.types import Episode, Feedback, Granularity

MU_Q = (1.0, -0.1, -1.0)


def test_ternary_bonus_hand_computed():
    b, m = A.classifier_bonus(np.array([0, 1, 2, -1]), np.array([0.5, 1.0, 0.8, 0.9]), MU_Q, "ternary")
    np.testing.assert_allclose(b, [0.5, -0.1, -0.8, 0.0], rtol=1e-6)
    assert m.tolist() == [True, True, True, False]


def test_binary_uses_first_and_last_entry():
    b, m = A.classifier_bonus(np.array([0, 1]), np.array([1.0, 0.5]), MU_Q, "binary")
    np.testing.assert_allclose(b, [1.0, -0.5])
    with pytest.raises(ValueError, match="binary labels"):
        A.classifier_bonus(np.array([2]), np.array([1.0]), MU_Q, "binary")


def test_regressor_confidence_and_bonus():
    e = np.array([0.0, 0.25, 0.5, 1.0, np.nan])
    np.testing.assert_allclose(A.regressor_confidence(e[:4]), [1.0, 0.5, 0.0, 1.0])
    b, m = A.regressor_bonus(e, MU_Q)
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
