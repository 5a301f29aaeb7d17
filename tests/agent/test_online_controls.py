"""Label controls on online feedback (issue 12): what oracle, shuffled and constant mean when
episodes arrive one at a time, and that the learner runs them."""

import numpy as np
import pytest

from neuroloop_nodes.agent import augmentation as A
from neuroloop_nodes.agent.config import AugmentationConfig, FeedbackConfig, LearnerConfig
from neuroloop_nodes.agent.online_controls import OnlineControls
from neuroloop_nodes.loop.matcher import FeedbackMatcher
from neuroloop_nodes.types import DecodeResult
from neuroloop_nodes.types import Episode, Feedback, Granularity

T = Granularity.TERNARY


def ep(eid, n=4, labels=None):
    return Episode(obs=np.zeros((n + 1, 25), np.float32), achieved_goal=np.zeros((n + 1, 3), np.float32),
                   desired_goal=np.zeros(3, np.float32), actions=np.zeros((n, 4), np.float32),
                   rewards=-np.ones(n, np.float32), successes=np.zeros(n, bool), episode_id=eid, source="online",
                   labels=labels or {})


def fb(classes, conf=1.0):
    c = np.asarray(classes, np.int64)
    return Feedback(T, c, np.full(len(c), conf, np.float32), None)


def cfg(labels):
    return AugmentationConfig(condition="q_augmentation", labels=labels)  # mu_q = (1.0, -0.1, -1.0)


def seeded(labels):
    """Controls that have seen 20 demonstration steps: 10 optimal (q bonus +1), 10 class 2 (-1)."""
    oc = OnlineControls()
    demos = [(ep(100, 10), fb([0] * 10)), (ep(101, 10), fb([2] * 10))]
    oc.observe([f for _, f in demos], A.prepare_demonstrations(demos, cfg("decoded"), np.random.default_rng(0)))
    return oc


def test_constant_is_the_running_mean_over_everything_seen_not_this_episodes():
    oc = seeded("constant")
    p = oc.prepare(ep(1), fb([0, 0, 0, -1]), cfg("constant"), np.random.default_rng(0))
    # (10 * 1 + 10 * -1 + 3 * 1) / 23, on the steps with a signal only
    np.testing.assert_allclose(p.bonus[:, 2], [3 / 23] * 3 + [0.0], rtol=1e-6)
    assert p.mask[:, 2].tolist() == [True, True, True, False]
    # the episode's own mean (what the control did before) would be +1: the episode's label
    assert not np.allclose(p.bonus[:3, 2], 1.0)


def test_shuffled_draws_from_every_decoded_step_seen_not_within_the_episode():
    oc = OnlineControls()
    many = [(ep(100 + i, 10), fb([2] * 10)) for i in range(10)]  # 100 steps decoded as class 2
    oc.observe([f for _, f in many], A.prepare_demonstrations(many, cfg("decoded"), np.random.default_rng(0)))
    p = oc.prepare(ep(1, 8), fb([0] * 7 + [-1]), cfg("shuffled"), np.random.default_rng(1))
    q = p.bonus[:7, 2]
    assert np.mean(q == np.float32(-1.0)) > 0.8  # mostly the pool's class 2, not this episode's class 0
    assert p.mask[:, 2].tolist() == [True] * 7 + [False]  # no signal stays no signal
    decoded = oc.prepare(ep(2, 8), fb([0] * 8), cfg("decoded"), np.random.default_rng(1))
    np.testing.assert_allclose(decoded.bonus[:, 2], 1.0)  # the decoded labels themselves are untouched


def test_oracle_uses_the_true_labels_the_matcher_attaches():
    m = FeedbackMatcher("ternary", rules=FeedbackConfig(mode="decoded", credit="forward_fill", wait_s=0.0))
    e = ep(7, 6)
    m.add_online(e, now=0.0)
    m.add_window(50, 0.0, online_episode=7, step=1, truth=(1, 2))  # true label 2 from step 1
    m.add_window(51, 0.0, online_episode=7, step=4, truth=(1, 0))  # true label 0 from step 4
    m.add_feedback(50, DecodeResult(0, 0.7, float("nan")))  # the decoder got window 50 wrong
    m.add_feedback(51, DecodeResult(0, 0.6, float("nan")))
    ((got, f),) = m.ready_online(1.0)
    np.testing.assert_array_equal(got.labels["ternary"], [-1, 2, 2, 2, 0, 0])
    np.testing.assert_array_equal(f.predicted_class, [-1, 0, 0, 0, 0, 0])
    oc = OnlineControls()
    p = oc.prepare(got, f, cfg("oracle"), np.random.default_rng(0))
    np.testing.assert_allclose(p.bonus[:, 2], [0.0, -1.0, -1.0, -1.0, 1.0, 1.0])  # confidence 1
    assert p.mask[:, 2].tolist() == [False] + [True] * 5  # the same steps as the decoded feedback
    with pytest.raises(ValueError, match=r"online episode 9: labels 'oracle' with online feedback needs"):
        oc.prepare(ep(9), fb([0] * 4), cfg("oracle"), np.random.default_rng(0))


def test_inverted_online_is_per_step():
    p = OnlineControls().prepare(ep(1), fb([0, 2, -1, 1]), cfg("inverted"), np.random.default_rng(0))
    np.testing.assert_allclose(p.bonus[:, 2], [-1.0, 1.0, 0.0, -0.1], rtol=1e-6)


def test_state_round_trip():
    oc = seeded("constant")
    oc.prepare(ep(1), fb([1, 1, 1, 1]), cfg("constant"), np.random.default_rng(0))
    again = OnlineControls()
    again.load_state_dict(oc.state_dict())
    assert again.n == oc.n == 24 and np.array_equal(again.bonus_count, oc.bonus_count)
    a = oc.prepare(ep(2), fb([0, 1, 2, 0]), cfg("shuffled"), np.random.default_rng(5))
    b = again.prepare(ep(2), fb([0, 1, 2, 0]), cfg("shuffled"), np.random.default_rng(5))
    np.testing.assert_array_equal(a.bonus, b.bonus)


@pytest.mark.parametrize("labels", ["oracle", "shuffled", "constant"])
def test_the_learner_runs_each_control_on_online_feedback(tiny_cfg, labels, tmp_path):
    import dataclasses

    from neuroloop_nodes.agent.learner import EnvSpec, Learner
    from neuroloop_nodes.sim.fetch import make_env

    cfg = dataclasses.replace(tiny_cfg, augmentation=AugmentationConfig(condition="all", labels=labels))
    env = make_env(cfg.env_id)
    learner = Learner(cfg, EnvSpec.from_env(env))
    env.reset(seed=0)
    e = env.rollout(learner.policy(explore=True))
    e.episode_id = 3
    m = FeedbackMatcher("ternary", rules=FeedbackConfig(mode="decoded", credit="forward_fill", wait_s=0.0))
    m.add_online(e, 0.0)
    m.add_window(1, 0.0, online_episode=3, step=0, truth=(1, 2))
    m.add_feedback(1, DecodeResult(0, 0.9, float("nan")))
    ((e, f),) = m.ready_online(1.0)
    learner.add_episode(e, f)  # before issue 12, oracle raised here: no episode.labels online
    assert learner.episodes == 1 and learner.online_controls.n == e.n_steps
    learner.save(tmp_path / "c.pt")
    again = Learner(cfg, EnvSpec.from_env(env))
    again.load_state_dict(Learner.read_checkpoint(tmp_path / "c.pt"))
    assert again.online_controls.n == e.n_steps


def test_centred_online_feedback_subtracts_the_running_mean_of_everything_seen():
    oc = seeded("decoded")
    c = AugmentationConfig(condition="q_augmentation", labels="decoded", centre=True)
    p = oc.prepare(ep(1), fb([0, 0, 0, -1]), c, np.random.default_rng(0))
    # raw bonus +1 on the three signal-carrying steps; the running mean over 23 steps is 3/23
    np.testing.assert_allclose(p.bonus[:, 2], [1 - 3 / 23] * 3 + [0.0], rtol=1e-6)
    np.testing.assert_allclose(p.centred_by[2], 3 / 23, rtol=1e-6)
    # constant, centred, adds exactly nothing; the tally goes on with the raw bonus
    q = oc.prepare(ep(2), fb([2, 2, 2, 2]), AugmentationConfig(condition="q_augmentation", labels="constant",
                                                              centre=True), np.random.default_rng(0))
    assert np.all(q.bonus == 0)
    np.testing.assert_allclose(oc.bonus_sum[2] / oc.bonus_count[2], (3 - 4) / 27, rtol=1e-6)


def test_feedback_mode_and_online_centre_control_the_online_feedback_alone(tiny_cfg):
    """Demonstrations keep augmentation.labels; online episodes take feedback.mode's label control."""
    import dataclasses

    from neuroloop_nodes.agent.learner import EnvSpec, Learner
    from neuroloop_nodes.sim.fetch import make_env

    env = make_env(tiny_cfg.env_id)
    env.reset(seed=0)
    probe = Learner(tiny_cfg, EnvSpec.from_env(env))
    e = env.rollout(probe.policy(explore=True))
    e.episode_id = 3

    def online_bonus(mode="decoded", **aug):
        cfg = dataclasses.replace(tiny_cfg, augmentation=AugmentationConfig(condition="q_augmentation", **aug),
                                  feedback=FeedbackConfig(mode=mode))
        learner = Learner(cfg, EnvSpec.from_env(env))
        m = FeedbackMatcher("ternary", rules=FeedbackConfig(mode="decoded", credit="forward_fill", wait_s=0.0))
        m.add_online(dataclasses.replace(e, labels={}), 0.0)
        m.add_window(1, 0.0, online_episode=3, step=0, truth=(1, 2))  # truly class 2, decoded as 0
        m.add_feedback(1, DecodeResult(0, 0.8, float("nan")))
        ((got, f),) = m.ready_online(1.0)
        learner.add_episode(got, f)
        return learner.buffer.bonus[0, : got.n_steps, 2].copy()  # the stored episode's Q bonus

    decoded = online_bonus(labels="decoded")
    oracle_online = online_bonus(labels="decoded", mode="oracle")
    oracle_both = online_bonus(labels="oracle", mode="oracle")
    np.testing.assert_array_equal(oracle_online, oracle_both)
    assert not np.array_equal(decoded, oracle_online)
    centred = online_bonus(labels="decoded", online_centre=True)
    assert not np.array_equal(decoded, centred)
    with pytest.raises(Exception, match="feedback.mode"):
        FeedbackConfig(mode="psychic")
    with pytest.raises(Exception, match="augmentation.labels"):  # an online-only control is not the demonstrations'
        AugmentationConfig(condition="q_augmentation", labels="shuffled_online")
    # a configuration written before feedback.mode says it as augmentation.online_labels
    old = LearnerConfig.from_dict({"augmentation": {"online_labels": "oracle", "condition": "q_augmentation"}})
    assert old.feedback.mode == "oracle" and old.feedback.online_augmentation(old.augmentation).labels == "oracle"


# -- issue 36: centring that leaves no mean, and the mean-matched controls ------------------------------

def cc(labels, centring="online"):
    """The learner's online copy of the augmentation (labels = feedback.mode, centred)."""
    return FeedbackConfig(mode=labels).online_augmentation(
        AugmentationConfig(condition="q_augmentation", centre=True, online_centring=centring))


def online_run(labels, centring, episodes, seed=0):
    """Every online episode's prepared demo under one control, from the same seeded pool (demonstrations
    decoded at mean 0, as in `seeded`) and the same decoded feedback per episode."""
    oc, rng = seeded("decoded"), np.random.default_rng(seed)
    return oc, [oc.prepare(ep(i, len(c)), fb(c), cc(labels, centring), rng) for i, c in enumerate(episodes)]


ONLINE = [[2, 2, 1, 2], [2, 0, 2, 2], [1, 2, 2, -1], [0, 2, 2, 2], [2, 2, 2, 1]]  # the robot decodes worse


def applied_mean(prepared):
    b = np.concatenate([p.bonus[:, 2][p.mask[:, 2]] for p in prepared])
    return float(b.mean())


def test_the_committed_rule_leaves_decoded_online_feedback_a_negative_mean_the_online_rule_does_not():
    _, committed = online_run("decoded", "all_steps", ONLINE)
    _, online = online_run("decoded", "online", ONLINE)
    assert applied_mean(committed) < -0.2  # the demonstrations' mean 0 sits above the online steps'
    assert abs(applied_mean(online)) < 0.12  # the online steps' own running mean: about nothing left
    # the first episode is centred by its own steps alone under the online rule: exactly mean 0
    np.testing.assert_allclose(online[0].bonus[:, 2][online[0].mask[:, 2]].mean(), 0.0, atol=1e-6)
    # the same steps are told apart alike: only the offset differs within an episode
    d = committed[1].bonus[:, 2] - online[1].bonus[:, 2]
    np.testing.assert_allclose(d[committed[1].mask[:, 2]], d[0], rtol=1e-5)


@pytest.mark.parametrize("centring", ["all_steps", "online"])
def test_constant_matched_gives_every_step_the_decoded_arms_running_mean(centring):
    _, decoded = online_run("decoded", centring, ONLINE)
    _, matched = online_run("constant_matched", centring, ONLINE)
    for k, p in enumerate(matched):
        want = applied_mean(decoded[: k + 1])  # decoded's applied bonus so far, this episode included
        np.testing.assert_allclose(p.bonus[:, 2][p.mask[:, 2]], want, rtol=1e-5, atol=1e-6)
        assert p.mask[:, 2].tolist() == decoded[k].mask[:, 2].tolist()
    assert len({float(p.bonus[0, 2]) for p in matched}) > 1  # a running mean, not one number


def test_the_online_rules_means_and_draws_cover_a_window_of_recent_episodes():
    """A cumulative mean lags a robot that improves and leaves the centred bonus a mean: the window
    follows it. constant_matched then tracks decoded's recent level, shuffled_online its recent draws."""
    def run(labels, k):
        oc = seeded("decoded")
        oc.__init__(k)
        rng = np.random.default_rng(0)
        return [oc.prepare(ep(i, 4), fb(c), cc(labels), rng) for i, c in enumerate(ONLINE)], oc
    decoded, oc = run("decoded", 2)
    matched, _ = run("constant_matched", 2)
    for k in range(1, len(ONLINE)):
        np.testing.assert_allclose(matched[k].bonus[0, 2], applied_mean(decoded[k - 1: k + 1]), rtol=1e-5, atol=1e-6)
    assert len(oc.online_sizes) == 2 and oc.online.n == 19
    # the last episode is centred by the mean of the last two (8 steps: raw -1 x 6, -0.1, +1 ... )
    raw = lambda c: {0: 1.0, 1: -0.1, 2: -1.0}[c]  # noqa: E731
    last2 = [raw(c) for e in ONLINE[-2:] for c in e if c >= 0]
    np.testing.assert_allclose(decoded[-1].bonus[0, 2], raw(ONLINE[-1][0]) - np.mean(last2), rtol=1e-5)


def test_shuffled_online_draws_from_the_online_steps_only():
    oc = OnlineControls()
    many = [(ep(100 + i, 10), fb([0] * 10)) for i in range(10)]  # 100 demonstration steps decoded optimal
    oc.observe([f for _, f in many], A.prepare_demonstrations(many, cfg("decoded"), np.random.default_rng(0)))
    rng = np.random.default_rng(3)
    oc.prepare(ep(1, 8), fb([2] * 8), cfg("decoded"), rng)  # 8 online steps decoded class 2
    p = oc.prepare(ep(2, 8), fb([0] * 7 + [-1]), cc("shuffled_online"), rng)
    # drawn from the 15 online steps (8 of class 2, this episode's 7 optimal ones), none of the 100 demos'
    # (centred by the draws' own mean: two values only, the class-2 draws below the optimal ones)
    assert len(set(p.bonus[:7, 2].tolist())) == 2 and p.mask[:, 2].tolist() == [True] * 7 + [False]
    assert oc.online.n == 15 and oc.n == 115
    s = oc.prepare(ep(3, 8), fb([2] * 8), cfg("shuffled"), np.random.default_rng(3))
    assert np.mean(s.bonus[:, 2] == np.float32(1.0)) > 0.6  # the committed shuffle: mostly the demonstrations'


def test_episode_mean_gives_each_step_its_episodes_mean_centred_bonus():
    _, decoded = online_run("decoded", "online", ONLINE)
    _, em = online_run("episode_mean", "online", ONLINE)
    for d, e in zip(decoded, em):
        m = d.mask[:, 2]
        np.testing.assert_allclose(e.bonus[m, 2], d.bonus[m, 2].mean(), rtol=1e-5, atol=1e-6)
        assert np.all(e.bonus[~m, 2] == 0)


def test_oracle_under_the_online_rule_is_centred_by_its_own_labels():
    oc = seeded("decoded")
    e = ep(1, 4, labels={"ternary": np.array([0, 0, 0, 0])})
    p = oc.prepare(e, fb([2, 2, 2, 2]), cc("oracle"), np.random.default_rng(0))
    np.testing.assert_allclose(p.bonus[:, 2], 0.0, atol=1e-6)  # all optimal: nothing above their own mean


def test_online_only_controls_are_refused_for_demonstrations():
    with pytest.raises(ValueError, match="control of online feedback"):
        A.prepare_demonstrations([(ep(1), fb([0] * 4))], cc("constant_matched"), np.random.default_rng(0))
    with pytest.raises(Exception, match="augmentation.labels"):
        AugmentationConfig(condition="q_augmentation", labels="shuffled_online").validate()
    with pytest.raises(Exception, match="augmentation.online_centring"):
        AugmentationConfig(condition="q_augmentation", online_centring="demos").validate()
    with pytest.raises(Exception, match="augmentation.online_window_episodes"):
        AugmentationConfig(condition="q_augmentation", online_window_episodes=0).validate()


def test_the_new_pool_state_round_trips_and_old_checkpoints_still_load():
    oc, _ = online_run("constant_matched", "online", ONLINE[:3])
    again = OnlineControls()
    again.load_state_dict(oc.state_dict())
    a = oc.prepare(ep(9), fb([2, 0, 2, 2]), cc("constant_matched"), np.random.default_rng(1))
    b = again.prepare(ep(9), fb([2, 0, 2, 2]), cc("constant_matched"), np.random.default_rng(1))
    np.testing.assert_array_equal(a.bonus, b.bonus)
    assert again.online_sizes == oc.online_sizes and again.window_episodes == 100
    old = {k: v for k, v in oc.state_dict().items() if k in ("cls", "conf", "err", "bonus_sum", "bonus_count")}
    legacy = OnlineControls()
    legacy.load_state_dict(old)  # a checkpoint from before the online pool
    assert legacy.n == oc.n and legacy.online.n == 0


def test_applied_tally_records_the_bonus_applied_and_the_labels_agreement():
    from neuroloop_nodes.agent.applied import AppliedTally

    oc = seeded("decoded")
    t = AppliedTally()
    truth = [np.array([2, 2, 1, 2]), np.array([2, 0, 2, 2]), np.array([0, 0, 0, 0])]
    for i, (c, y) in enumerate(zip(ONLINE[:3], truth)):
        p = oc.prepare(ep(i, 4, labels={"ternary": y}), fb(c), cc("decoded"), np.random.default_rng(0))
        t.observe(p, "decoded")
    s = t.summary()
    assert s["feedback_episodes"] == 3 and s["online_bonus_entries"] == 11  # one step without a window
    assert s["online_bonus_sd"] > 0
    # classes 0, 1, 2 true on 4+1+6 signal steps; decoded right on 1/4, 1/1, 6/6 of them
    np.testing.assert_allclose(s["online_label_agreement"], np.mean([1 / 4, 1.0, 1.0]))
    c = AppliedTally()
    c.observe(p, "constant_matched")
    assert c.summary()["online_label_agreement"] is None  # no labels applied, no agreement
