"""Figures like the paper's (matplotlib, Agg backend, PNG).

  curves_<granularity>.png   success rate vs env steps, one line per condition
                             (mean over seeds, 95 % t-confidence band), one
                             panel per interaction task; Baseline and pure
                             online (no neural signal, so no granularity)
                             drawn on every granularity's figure
  noise_ablation.png         AUC and final success vs decoder noise tau
  finetune_ablation.png      AUC and final success vs finetune threshold
  controls.png               AUC of decoded labels vs the label controls

Each function returns the paths it wrote (nothing when the sweep has no
data for it). Bands use the t distribution across seeds: with 2-3 seeds
they are wide, which is the honest picture.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from neuroloop_nodes.experiments.stats import aggregate_curves, t_ci
from neuroloop_nodes.types import GRANULARITIES, INTERACTION_TASKS

__all__ = ["make_figures", "COLORS"]

COLORS = {"none": "#7f7f7f", "baseline": "#000000", "prioritization": "#1f77b4", "reward": "#2ca02c",
          "q_augmentation": "#d62728", "all": "#9467bd"}
LABEL = {"none": "Pure online", "baseline": "Baseline", "prioritization": "Prioritization", "reward": "Reward",
         "q_augmentation": "Q-Augmentation", "all": "All"}
TASKS = INTERACTION_TASKS
SUPTITLE_NOTE = "synthetic data"


def _plt():
    # matplotlib only when a figure is drawn (a slow import)
    import matplotlib

    matplotlib.use("Agg")
    # pyplot once the backend is chosen
    import matplotlib.pyplot as plt

    return plt


def _eq(col: pd.Series, v) -> pd.Series:
    if v is None or (isinstance(v, float) and np.isnan(v)):
        return col.isna()
    return col == v if not isinstance(v, float) else np.isclose(col.astype(float), v)


def _is_default(s: pd.DataFrame, defaults: dict, skip: tuple[str, ...]) -> pd.Series:
    """Rows whose applicable factors equal the sweep defaults (NaN = not applicable counts as default)."""
    m = pd.Series(True, index=s.index)
    for k in ("labels", "noise_tau", "finetune_threshold", "beta"):
        if k in skip or k not in s.columns:
            continue
        m &= s[k].isna() | _eq(s[k], defaults[k])
    if "overrides" in s.columns:
        m &= s["overrides"].astype(object).fillna("") == ""
    if "replicate" in s.columns:
        m &= s["replicate"] == 0
    return m


def _grid(results: pd.DataFrame, trials) -> np.ndarray:
    r = results[results["trial"].isin(list(trials))]
    budget = float(r["total_steps"].max()) if "total_steps" in r.columns else float(r["env_steps"].max())
    every = int(r["eval_every_steps"].max()) if "eval_every_steps" in r.columns else 0
    n = int(budget // max(every // 2, 1)) + 1 if every else 101
    return np.linspace(0, budget, min(max(n, 21), 401))


def curves_by_granularity(results, summ, defaults, out: Path, n_seeds_note: str) -> list[Path]:
    plt = _plt()
    paths = []
    d = summ[_is_default(summ, defaults, ())]
    grans = [g for g in GRANULARITIES if (d["granularity"] == g).any()]
    if not grans and (d["condition"].isin(["baseline", "none"])).any():
        grans = [None]
    tasks = [t for t in TASKS if (d["task"] == t).any()] or ["passive"]
    for gran in grans:
        fig, axes = plt.subplots(1, len(tasks), figsize=(5.2 * len(tasks), 4.0), sharey=True, squeeze=False)
        for ax, task in zip(axes[0], tasks):
            sel = d[(d["task"].isna() | (d["task"] == task)) &
                    (d["granularity"].isna() | (d["granularity"] == gran))]
            if "finetune_threshold" in sel.columns:
                sel = sel[sel["finetune_threshold"].isna() | _eq(sel["finetune_threshold"], defaults["finetune_threshold"])]
            grid = _grid(results, sel["trial"]) if len(sel) else np.linspace(0, 1, 2)
            for cond in COLORS:
                cell = sel[sel["condition"] == cond]
                if cell.empty:
                    continue
                m, h, n = aggregate_curves(results, cell, grid)
                ax.plot(grid, m, color=COLORS[cond], label=f"{LABEL[cond]} (n={n})", lw=1.8,
                        ls="--" if cond in ("none", "baseline") else "-")
                if n > 1:
                    ax.fill_between(grid, np.clip(m - h, 0, 1), np.clip(m + h, 0, 1), color=COLORS[cond], alpha=0.15, lw=0)
            ax.set_title(f"{task}")
            ax.set_xlabel("env steps (injected included)")
            ax.set_ylim(-0.02, 1.02)
            ax.grid(alpha=0.3)
        axes[0][0].set_ylabel("evaluation success rate")
        axes[0][-1].legend(fontsize=8, loc="upper left")
        fig.suptitle(f"Success rate, {gran or 'no neural signal'} decoder; mean and 95% CI over seeds "
                     f"({SUPTITLE_NOTE}, {n_seeds_note})", fontsize=10)
        fig.tight_layout()
        p = out / f"curves_{gran or 'baseline'}.png"
        fig.savefig(p, dpi=90)
        plt.close(fig)
        paths.append(p)
    return paths


def _ablation(summ, defaults, factor: str, xlabel: str, fname: str, out: Path, n_seeds_note: str,
              metrics=("auc", "final")) -> list[Path]:
    plt = _plt()
    s = summ[_is_default(summ, defaults, (factor,))]
    s = s[s[factor].notna()]
    if s[factor].nunique() < 2:
        return []
    fig, axes = plt.subplots(1, len(metrics), figsize=(5.0 * len(metrics), 3.8), squeeze=False)
    groups = [c for c in ("condition", "granularity", "task") if c in s.columns]
    for ax, metric in zip(axes[0], metrics):
        for key, g in s.groupby(groups, dropna=False, sort=False):
            if g[factor].nunique() < 2:
                continue
            cond = key[0]
            xs, ms, hs = [], [], []
            for x, gx in g.groupby(factor):
                m, h = t_ci(gx[metric].to_numpy(float)[:, None], axis=0)
                xs.append(x)
                ms.append(m[0])
                hs.append(0 if np.isnan(h[0]) else h[0])
            lab = " ".join(str(k) for k in key[1:] if isinstance(k, str))
            ax.errorbar(xs, ms, yerr=hs, marker="o", capsize=3, color=COLORS.get(cond), label=f"{LABEL.get(cond, cond)} {lab}")
        base = summ[(summ["condition"] == "baseline") & _is_default(summ, defaults, (factor,))
                    & summ["task"].isin(s["task"].dropna().unique())]
        if factor != "finetune_threshold" and not base.empty:
            for (task, b), ls in zip(base.groupby("task"), ("--", ":", "-.")):
                m, h = t_ci(b[metric].to_numpy(float)[:, None], axis=0)
                ax.axhline(m[0], color="k", ls=ls, lw=1, label=f"Baseline {task}")
                if not np.isnan(h[0]):
                    ax.axhspan(m[0] - h[0], m[0] + h[0], color="k", alpha=0.07)
        ax.set_xlabel(xlabel)
        if metric in ("auc", "final"):
            ax.set_ylim(-0.02, 1.02)
        ax.set_ylabel({"auc": "AUC of success curve (mean success)", "final": "final success"}.get(metric, metric))
        ax.grid(alpha=0.3)
    axes[0][-1].legend(fontsize=7)
    fig.suptitle(f"{xlabel} ablation; mean and 95% CI over seeds ({SUPTITLE_NOTE}, {n_seeds_note})", fontsize=10)
    fig.tight_layout()
    p = out / fname
    fig.savefig(p, dpi=90)
    plt.close(fig)
    return [p]


def controls_figure(summ, defaults, out: Path, n_seeds_note: str) -> list[Path]:
    plt = _plt()
    s = summ[_is_default(summ, defaults, ("labels",)) & summ["labels"].notna()]
    if s["labels"].nunique() < 2:
        return []
    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    combos = s.groupby(["condition", "granularity", "task"], sort=False)["labels"].nunique()
    with_controls = set(combos[combos > 1].index)
    keys = [k for k in s.groupby(["condition", "granularity", "task", "labels"], sort=False).groups
            if k[:3] in with_controls]
    xs = np.arange(len(keys))
    for i, k in enumerate(keys):
        g = s[(s["condition"] == k[0]) & (s["granularity"] == k[1]) & (s["task"] == k[2]) & (s["labels"] == k[3])]
        m, h = t_ci(g["auc"].to_numpy(float)[:, None], axis=0)
        ax.bar(i, m[0], yerr=0 if np.isnan(h[0]) else h[0], color=COLORS.get(k[0]), alpha=1.0 if k[3] == "decoded" else 0.5,
               capsize=3)
        ax.scatter(np.full(len(g), i), g["auc"], color="k", s=8, zorder=3)
    ax.set_xticks(xs, [f"{LABEL.get(k[0], k[0])}\n{k[3]}\n{k[1]} {k[2]}" for k in keys], fontsize=7)
    base = summ[(summ["condition"] == "baseline") & _is_default(summ, defaults, ())
                & summ["task"].isin({k[2] for k in keys})]
    for (task, b), ls in zip(base.groupby("task"), ("--", ":", "-.")):
        ax.axhline(b["auc"].mean(), color="k", ls=ls, lw=1, label=f"Baseline {task}")
    ax.set_ylabel("AUC of success curve")
    ax.set_ylim(0, 1.02)
    ax.legend(fontsize=7)
    ax.set_title(f"Label controls (dots: seeds; {SUPTITLE_NOTE}, {n_seeds_note})", fontsize=10)
    fig.tight_layout()
    p = out / "controls.png"
    fig.savefig(p, dpi=90)
    plt.close(fig)
    return [p]


def make_figures(results: pd.DataFrame, summ: pd.DataFrame, defaults: dict, out: str | Path,
                 n_seeds_note: str = "") -> list[Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = curves_by_granularity(results, summ, defaults, out, n_seeds_note)
    paths += _ablation(summ, defaults, "noise_tau", "decoder noise tau", "noise_ablation.png", out, n_seeds_note)
    paths += _ablation(summ, defaults, "finetune_threshold", "finetune threshold", "finetune_ablation.png", out,
                       n_seeds_note)
    paths += controls_figure(summ, defaults, out, n_seeds_note)
    return paths
