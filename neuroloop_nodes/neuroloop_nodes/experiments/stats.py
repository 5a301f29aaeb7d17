"""Statistics of a sweep: per-seed summaries, paired comparisons vs Baseline, noise floor.

Per trial (= one seed of one configuration), from its evaluation curve
(success rate at env steps, injected steps included):

  steps_to_<L>   first evaluated env step with success >= L (L = 0.5, 0.8, 0.9),
                 linearly interpolated between the two evaluations that
                 bracket the crossing; NaN when never reached. For
                 comparisons a trial that never reached L counts as the
                 budget (right-censored: a lower bound, which shrinks
                 differences); ``reached_<L>`` says how many did.
  auc            area under the success curve over [0, budget] divided by
                 the budget (mean success over training, in [0, 1]); the
                 curve is held at its last value up to the budget.
  final          success at the last evaluation.

Paired comparisons: each condition cell against the Baseline trials with
the same interaction task, finetune threshold and overrides, paired by seed
(only seeds both have). Difference = condition - Baseline (for steps_to,
negative = faster). 95 % CI: percentile bootstrap over seeds of the mean
paired difference (10,000 resamples, seeded). p: exact two-sided sign-flip
permutation test of the mean paired difference (all 2^n sign patterns for
n <= 16 pairs, else 20,000 random ones), which assumes nothing about the
distribution; with n seeds its smallest possible p is 2 / 2^n (0.25 at
n = 3), so small-seed studies cannot reach significance - by design, not
by accident. Holm's step-down correction over all comparisons of one metric
(family-wise error).

Noise floor: configurations run again with other seeds (``noise_floor`` in
the sweep, replicate r has seed + r * offset) compared with themselves in
exactly the same way. A difference between conditions that is not larger
than this same-configuration difference is not evidence of anything.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd

__all__ = ["LEVELS", "METRICS", "steps_to", "auc", "curve_summary", "seed_summaries", "bootstrap_ci", "sign_flip_p",
           "holm", "paired_comparisons", "noise_floor", "condition_table", "aggregate_curves", "t_ci", "cell_label"]

LEVELS = (0.5, 0.8, 0.9)
METRICS = tuple(f"steps_to_{L}" for L in LEVELS) + ("auc", "final")
CELL = ["condition", "labels", "granularity", "task", "noise_tau", "finetune_threshold", "beta", "overrides"]
MATCH = ["task", "finetune_threshold", "overrides"]  # what a comparison holds fixed besides the seed


# ----------------------------------------------------------------------------- one curve
def steps_to(steps, success, level: float) -> float:
    """First env step at which the curve reaches ``level`` (interpolated); NaN if never."""
    s = np.asarray(steps, float)
    y = np.asarray(success, float)
    hit = np.nonzero(y >= level - 1e-12)[0]
    if len(hit) == 0:
        return float("nan")
    i = int(hit[0])
    if i == 0:
        return float(s[0])
    x0, x1, y0, y1 = s[i - 1], s[i], y[i - 1], y[i]
    return float(x0 + (level - y0) * (x1 - x0) / (y1 - y0)) if y1 != y0 else float(x1)


def auc(steps, success, budget: float | None = None) -> float:
    """Mean success over [steps[0], budget] (trapezoid; held at the last value past the last evaluation)."""
    s = np.asarray(steps, float)
    y = np.asarray(success, float)
    if len(s) == 0:
        return float("nan")
    end = float(budget) if budget is not None else float(s[-1])
    if end > s[-1]:
        s, y = np.append(s, end), np.append(y, y[-1])
    keep = s <= end
    s, y = s[keep], y[keep]
    if len(s) < 2 or s[-1] == s[0]:
        return float(y[-1])
    return float(np.trapezoid(y, s) / (s[-1] - s[0]))


def curve_summary(steps, success, budget: float | None = None) -> dict:
    order = np.argsort(np.asarray(steps, float), kind="stable")
    s = np.asarray(steps, float)[order]
    y = np.asarray(success, float)[order]
    out = {f"steps_to_{L}": steps_to(s, y, L) for L in LEVELS}
    out["auc"] = auc(s, y, budget)
    out["final"] = float(y[-1]) if len(y) else float("nan")
    out["n_evals"] = len(y)
    out["last_step"] = float(s[-1]) if len(s) else float("nan")
    return out


def seed_summaries(results: pd.DataFrame, budget: float | None = None) -> pd.DataFrame:
    """One row per trial: its factors plus the metrics. ``budget`` default: the trial's total_steps."""
    rows = []
    factor_cols = [c for c in CELL + ["seed", "base_seed", "replicate", "studies"] if c in results.columns]
    for trial, g in results.groupby("trial", sort=False):
        b = budget
        if b is None and "total_steps" in g.columns:
            b = float(g["total_steps"].iloc[0])
        if b is None:
            b = float(g["env_steps"].max())
        summ = curve_summary(g["env_steps"].to_numpy(), g["success_rate"].to_numpy(), b)
        row = {"trial": trial, **{c: g[c].iloc[0] for c in factor_cols}, "budget": b, **summ}
        for L in LEVELS:
            v = row[f"steps_to_{L}"]
            row[f"reached_{L}"] = bool(np.isfinite(v))
            row[f"steps_to_{L}_cens"] = float(v) if np.isfinite(v) else float(b)
        rows.append(row)
    df = pd.DataFrame(rows)
    if "overrides" in df.columns:
        df["overrides"] = df["overrides"].astype(object).fillna("")
    return df


# ----------------------------------------------------------------------------- inference
def bootstrap_ci(x, level: float = 0.95, n_boot: int = 10_000, seed: int = 0, stat=np.mean) -> tuple[float, float]:
    """Percentile bootstrap CI of stat(x) over resamples of x (NaN for fewer than 2 values)."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if len(x) < 2:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(x), size=(n_boot, len(x)))
    boots = stat(x[idx], axis=1)
    a = (1 - level) / 2
    return float(np.quantile(boots, a)), float(np.quantile(boots, 1 - a))


def sign_flip_p(d, n_random: int = 20_000, seed: int = 0) -> float:
    """Two-sided sign-flip permutation p-value of mean(d) = 0 (exact for len(d) <= 16)."""
    d = np.asarray(d, float)
    d = d[np.isfinite(d)]
    n = len(d)
    if n == 0:
        return float("nan")
    obs = abs(d.mean())
    if obs == 0:
        return 1.0
    if n <= 16:
        signs = np.array(list(itertools.product((1.0, -1.0), repeat=n)))
    else:
        signs = np.random.default_rng(seed).choice((1.0, -1.0), size=(n_random, n))
    null = np.abs((signs * d).mean(axis=1))
    return float(np.mean(null >= obs - 1e-12 * max(1.0, obs)))


def holm(pvals) -> np.ndarray:
    """Holm step-down adjusted p-values (NaN entries stay NaN and do not count)."""
    p = np.asarray(pvals, float)
    out = np.full_like(p, np.nan)
    ok = np.isfinite(p)
    q = p[ok]
    m = len(q)
    if m == 0:
        return out
    order = np.argsort(q, kind="stable")
    adj = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, (m - rank) * q[i])
        adj[i] = min(1.0, running)
    out[ok] = adj
    return out


def t_ci(values: np.ndarray, axis: int = 0, level: float = 0.95):
    """Mean and half-width of the t confidence interval across ``axis`` (NaN half-width for n < 2)."""
    # scipy only for this computation
    from scipy import stats

    v = np.asarray(values, float)
    n = v.shape[axis]
    m = v.mean(axis=axis)
    if n < 2:
        return m, np.full_like(m, np.nan)
    se = v.std(axis=axis, ddof=1) / math.sqrt(n)
    return m, se * stats.t.ppf(0.5 + level / 2, n - 1)


# ----------------------------------------------------------------------------- tables
def _metric_col(metric: str) -> str:
    return f"{metric}_cens" if metric.startswith("steps_to_") else metric


def cell_label(r) -> str:
    get = r.get if isinstance(r, dict) else (lambda k, d=None: r[k] if k in r and not _isna(r[k]) else d)
    parts = [str(get("condition"))]
    lab = get("labels")
    if lab not in (None, "decoded") and not _isna(lab):
        parts[0] += f"+{lab}"
    for k, fmt in (("granularity", "{}"), ("task", "{}"), ("noise_tau", "tau={:g}"),
                   ("finetune_threshold", "ft={:g}"), ("beta", "beta={:g}")):
        v = get(k)
        if v is not None and not _isna(v):
            parts.append(fmt.format(v))
    if get("overrides"):
        parts.append(f"set {get('overrides')}")
    return " ".join(parts)


def _isna(v) -> bool:
    try:
        return bool(pd.isna(v))
    except (TypeError, ValueError):
        return False


def _key(row, cols) -> tuple:
    return tuple(None if _isna(row[c]) else row[c] for c in cols)


def _pairs(a: pd.DataFrame, b: pd.DataFrame, col: str) -> tuple[np.ndarray, np.ndarray, list]:
    ma = dict(zip(a["base_seed"], a[col]))
    mb = dict(zip(b["base_seed"], b[col]))
    seeds = sorted(set(ma) & set(mb))
    return np.array([ma[s] for s in seeds], float), np.array([mb[s] for s in seeds], float), seeds


def _compare(a, b, col, seed=0) -> dict:
    xa, xb, seeds = _pairs(a, b, col)
    d = xa - xb
    lo, hi = bootstrap_ci(d, seed=seed)
    return {"n_pairs": len(seeds), "mean": float(np.mean(xa)) if len(xa) else np.nan,
            "mean_ref": float(np.mean(xb)) if len(xb) else np.nan,
            "diff": float(np.mean(d)) if len(d) else np.nan, "ci_lo": lo, "ci_hi": hi,
            "mean_abs_diff": float(np.mean(np.abs(d))) if len(d) else np.nan, "p": sign_flip_p(d)}


def paired_comparisons(summ: pd.DataFrame, metrics=METRICS, ref: str = "baseline") -> pd.DataFrame:
    """Every non-reference cell vs the matching reference cell, paired by seed; Holm per metric."""
    s = summ[summ["replicate"] == 0] if "replicate" in summ.columns else summ
    s = s.copy()
    for c in CELL:
        if c not in s.columns:
            s[c] = np.nan
    s["overrides"] = s["overrides"].astype(object).fillna("")
    refs = s[s["condition"] == ref]
    rows = []
    for key, cell in s[s["condition"] != ref].groupby(CELL, dropna=False, sort=False):
        first = cell.iloc[0]
        want = {c: first[c] for c in MATCH if not _isna(first[c]) and not (c == "overrides" and first[c] == "")}
        cand = refs
        for c, v in want.items():
            cand = cand[cand[c] == v]
        if "overrides" not in want:
            cand = cand[cand["overrides"] == first["overrides"]]
        if "finetune_threshold" not in want and len(cand):  # pure online: vs the earliest-injecting Baseline
            cand = cand[cand["finetune_threshold"] == cand["finetune_threshold"].min()]
        for rkey, rcell in cand.groupby(MATCH, dropna=False, sort=False):
            for metric in metrics:
                col = _metric_col(metric)
                r = {c: (None if _isna(first[c]) else first[c]) for c in CELL}
                if _isna(first["task"]):
                    r["task"] = rcell.iloc[0]["task"]
                if _isna(first["finetune_threshold"]):
                    r["finetune_threshold"] = rcell.iloc[0]["finetune_threshold"]
                r.update(comparison=f"{cell_label(first)} vs {ref} {rcell.iloc[0]['task']} "
                                    f"ft={rcell.iloc[0]['finetune_threshold']:g}",
                         metric=metric, **_compare(cell, rcell, col))
                if metric.startswith("steps_to_"):
                    L = metric.removeprefix("steps_to_")
                    xa, xb, _ = _pairs(cell, rcell, f"reached_{L}")
                    r["reached"] = int(np.nansum(xa))
                    r["reached_ref"] = int(np.nansum(xb))
                rows.append(r)
    out = pd.DataFrame(rows)
    if out.empty:
        return out
    out["p_holm"] = np.nan
    for metric, g in out.groupby("metric"):
        out.loc[g.index, "p_holm"] = holm(g["p"].to_numpy())
    return out


def noise_floor(summ: pd.DataFrame, metrics=METRICS) -> pd.DataFrame:
    """Replicate r of a configuration vs replicate 0 of the same configuration, paired by base seed."""
    if "replicate" not in summ.columns or not (summ["replicate"] > 0).any():
        return pd.DataFrame()
    s = summ.copy()
    s["overrides"] = s["overrides"].astype(object).fillna("") if "overrides" in s.columns else ""
    rows = []
    for key, cell in s.groupby(CELL, dropna=False, sort=False):
        ref = cell[cell["replicate"] == 0]
        for rep, rc in cell[cell["replicate"] > 0].groupby("replicate"):
            first = rc.iloc[0]
            for metric in metrics:
                col = _metric_col(metric)
                r = {c: (None if _isna(first[c]) else first[c]) for c in CELL}
                r.update(comparison=f"{cell_label(first)}: replicate {rep} vs replicate 0", replicate=int(rep),
                         metric=metric, **_compare(rc, ref, col),
                         seed_sd=float(pd.concat([ref[col], rc[col]]).std(ddof=1)))
                rows.append(r)
    return pd.DataFrame(rows)


def condition_table(summ: pd.DataFrame, metrics=METRICS) -> pd.DataFrame:
    """Per configuration (replicate 0): n seeds, mean and SD across seeds of each metric, reached counts."""
    s = summ[summ["replicate"] == 0] if "replicate" in summ.columns else summ
    rows = []
    for key, cell in s.groupby([c for c in CELL if c in s.columns], dropna=False, sort=False):
        first = cell.iloc[0]
        r = {"configuration": cell_label(first), **{c: first[c] for c in CELL if c in cell.columns},
             "n_seeds": len(cell)}
        for metric in metrics:
            col = _metric_col(metric)
            r[f"{metric}_mean"] = float(cell[col].mean())
            r[f"{metric}_sd"] = float(cell[col].std(ddof=1)) if len(cell) > 1 else float("nan")
            if metric.startswith("steps_to_"):
                r[f"{metric}_reached"] = int(cell[f"reached_{metric.removeprefix('steps_to_')}"].sum())
        rows.append(r)
    return pd.DataFrame(rows)


def aggregate_curves(results: pd.DataFrame, cell: pd.DataFrame, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Mean success on ``grid`` across the trials of ``cell`` (interpolated) and the t-CI half-width."""
    curves = []
    for trial in cell["trial"]:
        g = results[results["trial"] == trial].sort_values("env_steps")
        x, y = g["env_steps"].to_numpy(float), g["success_rate"].to_numpy(float)
        if len(x) == 0:
            continue
        curves.append(np.interp(grid, x, y, left=y[0], right=y[-1]))
    if not curves:
        return np.full(len(grid), np.nan), np.full(len(grid), np.nan), 0
    m, h = t_ci(np.stack(curves), axis=0)
    return m, h, len(curves)
