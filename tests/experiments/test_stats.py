"""Statistics on constructed data with known answers."""

import itertools

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from neuroloop_nodes.experiments import stats


def test_steps_to_threshold_interpolates_and_is_nan_when_never_reached():
    s, y = [0, 10, 20, 30], [0.0, 0.4, 0.6, 1.0]
    assert stats.steps_to(s, y, 0.5) == pytest.approx(15.0)
    assert stats.steps_to(s, y, 0.8) == pytest.approx(25.0)
    assert stats.steps_to(s, y, 0.9) == pytest.approx(27.5)
    assert stats.steps_to(s, y, 0.0) == 0.0
    assert np.isnan(stats.steps_to(s, [0.1, 0.2, 0.3, 0.4], 0.5))
    assert stats.steps_to([0, 10, 20], [0.0, 0.9, 0.2], 0.5) == pytest.approx(10 * 0.5 / 0.9)  # first crossing


def test_auc_is_mean_success_over_the_budget():
    assert stats.auc([0, 50, 100], [0.5, 0.5, 0.5]) == pytest.approx(0.5)
    assert stats.auc(np.linspace(0, 100, 11), np.linspace(0, 1, 11)) == pytest.approx(0.5)
    # ramp to 1 at step 50, then held at 1 up to the budget of 100
    assert stats.auc([0, 50], [0.0, 1.0], budget=100) == pytest.approx(0.75)
    # evaluations past the budget are ignored
    assert stats.auc([0, 100, 200], [0.0, 1.0, 0.0], budget=100) == pytest.approx(0.5)


def test_sign_flip_p_exact_values():
    assert stats.sign_flip_p([1, 2, 3]) == pytest.approx(2 / 8)  # the smallest p with 3 pairs
    assert stats.sign_flip_p([1, 1, 1, 1, 1]) == pytest.approx(2 / 32)
    assert stats.sign_flip_p([1, -1]) == 1.0
    d = np.array([3.0, -1.0, 2.0, 2.0])
    brute = np.mean([abs((np.array(sg) * d).mean()) >= abs(d.mean()) - 1e-12
                     for sg in itertools.product([1, -1], repeat=4)])
    assert stats.sign_flip_p(d) == pytest.approx(brute) == pytest.approx(4 / 16)


def test_holm_known_answer():
    adj = stats.holm([0.01, 0.04, 0.03, 0.2])
    np.testing.assert_allclose(adj, [0.04, 0.09, 0.09, 0.2])
    adj = stats.holm([0.5, np.nan, 0.6])
    np.testing.assert_allclose(adj, [1.0, np.nan, 1.0])
    try:
        from statsmodels.stats.multitest import multipletests
    except ImportError:
        return
    p = np.random.default_rng(0).uniform(0, 0.2, 12)
    np.testing.assert_allclose(stats.holm(p), multipletests(p, method="holm")[1])


def test_bootstrap_ci_degenerate_and_coverage():
    assert stats.bootstrap_ci([2.0, 2.0, 2.0]) == (2.0, 2.0)
    assert all(np.isnan(stats.bootstrap_ci([1.0])))
    rng = np.random.default_rng(1)
    cover = 0
    for i in range(200):
        lo, hi = stats.bootstrap_ci(rng.normal(1.0, 1.0, 30), n_boot=2000, seed=i)
        cover += lo <= 1.0 <= hi
    assert 0.88 <= cover / 200 <= 0.99


def test_t_ci_half_width():
    m, h = stats.t_ci(np.array([[0.0, 0.0], [1.0, 1.0]]), axis=0)
    np.testing.assert_allclose(m, [0.5, 0.5])
    np.testing.assert_allclose(h, sps.t.ppf(0.975, 1) * np.sqrt(0.5) / np.sqrt(2))


def _summ(rows):
    df = pd.DataFrame(rows)
    for c in stats.CELL:
        if c not in df.columns:
            df[c] = np.nan
    df["overrides"] = ""
    for L in stats.LEVELS:
        col = f"steps_to_{L}"
        if col not in df.columns:
            df[col] = np.nan
        df[f"reached_{L}"] = np.isfinite(df[col])
        df[f"{col}_cens"] = df[col].fillna(df["budget"])
    return df


def _row(cond, seed, auc, rep=0, task="passive", **kw):
    return dict(trial=f"{cond}-{task}-{seed}-{rep}", condition=cond, task=task, finetune_threshold=0.0,
                granularity=None if cond == "baseline" else "ternary", seed=seed + 1000 * rep, base_seed=seed,
                replicate=rep, auc=auc, final=auc, budget=100.0, **kw)


def test_paired_comparisons_known_shift_pairs_by_seed_and_holm():
    base = [0.2, 0.5, 0.3, 0.6, 0.4]
    rows = [_row("baseline", i, a) for i, a in enumerate(base)]
    rows += [_row("q_augmentation", i, a + 0.1) for i, a in reversed(list(enumerate(base)))]  # order must not matter
    rows += [_row("prioritization", i, a) for i, a in enumerate(base)]
    rows += [_row("all", i, a + 0.2) for i, a in enumerate(base) if i != 4]  # seed 4 missing
    c = stats.paired_comparisons(_summ(rows), metrics=("auc",)).set_index("condition")
    q = c.loc["q_augmentation"]
    assert q["n_pairs"] == 5 and q["diff"] == pytest.approx(0.1)
    assert (q["ci_lo"], q["ci_hi"]) == (pytest.approx(0.1), pytest.approx(0.1))
    assert q["p"] == pytest.approx(2 / 32)
    assert c.loc["prioritization", "p"] == 1.0 and c.loc["prioritization", "diff"] == 0.0
    a = c.loc["all"]
    assert a["n_pairs"] == 4 and a["diff"] == pytest.approx(0.2) and a["p"] == pytest.approx(2 / 16)
    # Holm over the three: sorted p 0.0625 (x3), 0.125 (x2 -> 0.25), 1.0
    assert q["p_holm"] == pytest.approx(0.1875) and a["p_holm"] == pytest.approx(0.25)
    assert c.loc["prioritization", "p_holm"] == 1.0


def test_comparison_matches_task_and_threshold_and_censors_steps():
    rows = [_row("baseline", i, 0.5, task=t, **{"steps_to_0.5": 40.0}) for i in range(3) for t in ("passive", "active")]
    rows += [_row("q_augmentation", i, 0.6, task="passive", **{"steps_to_0.5": 10.0}) for i in range(3)]
    rows += [_row("q_augmentation", i, 0.1, task="active") for i in range(3)]  # never reaches 0.5
    rows += [dict(_row("none", i, 0.0), task=None, granularity=None, finetune_threshold=None) for i in range(3)]
    c = stats.paired_comparisons(_summ(rows), metrics=("steps_to_0.5", "auc"))
    s = c[c["metric"] == "steps_to_0.5"].set_index(["condition", "task"])
    assert s.loc[("q_augmentation", "passive"), "diff"] == pytest.approx(-30.0)
    assert s.loc[("q_augmentation", "active"), "diff"] == pytest.approx(100.0 - 40.0)  # censored at the budget
    assert s.loc[("q_augmentation", "active"), "reached"] == 0 and s.loc[("q_augmentation", "active"), "reached_ref"] == 3
    # pure online has no task: compared with the Baseline of each task
    assert set(s.loc["none"].index) == {"passive", "active"}


def test_noise_floor_same_configuration_repeated():
    rng = np.random.default_rng(0)
    a = rng.uniform(0.3, 0.7, 4)
    noise = np.array([0.05, -0.05, 0.05, -0.05])
    rows = [_row("baseline", i, a[i]) for i in range(4)] + [_row("baseline", i, a[i] + noise[i], rep=1) for i in range(4)]
    f = stats.noise_floor(_summ(rows), metrics=("auc",)).iloc[0]
    assert f["n_pairs"] == 4 and f["diff"] == pytest.approx(0.0, abs=1e-12)
    assert f["mean_abs_diff"] == pytest.approx(0.05)
    assert f["p"] == 1.0
    # replicates are not compared with Baseline as if they were a condition
    assert stats.paired_comparisons(_summ(rows), metrics=("auc",)).empty


def test_seed_summaries_and_curves_from_results_rows():
    res = pd.DataFrame({
        "trial": ["a"] * 4 + ["b"] * 4, "condition": "q_augmentation", "granularity": "ternary", "task": "passive",
        "seed": [0] * 4 + [1] * 4, "base_seed": [0] * 4 + [1] * 4, "replicate": 0, "total_steps": 30,
        "env_steps": [0, 10, 20, 30] * 2, "success_rate": [0, 0.4, 0.6, 1.0, 0, 0.2, 0.2, 0.4]})
    s = stats.seed_summaries(res).set_index("trial")
    assert s.loc["a", "steps_to_0.5"] == pytest.approx(15) and s.loc["a", "final"] == 1.0
    assert np.isnan(s.loc["b", "steps_to_0.5"]) and s.loc["b", "steps_to_0.5_cens"] == 30
    assert s.loc["a", "auc"] == pytest.approx((2 + 5 + 8) / 30)
    m, h, n = stats.aggregate_curves(res, s.reset_index(), np.array([0.0, 30.0]))
    np.testing.assert_allclose(m, [0.0, 0.7])
    assert n == 2 and h[0] == 0.0
    t = stats.condition_table(s.reset_index())
    assert t.iloc[0]["n_seeds"] == 2 and t.iloc[0]["steps_to_0.5_reached"] == 1
