"""Tables and figure of the no-demonstrations study (README.md here) from the runs of `signal_no_demos`,
and of the few-demonstrations study (../few_demos/) from those of `signal_few_demos`.

    .venv/bin/python docs/results/signal/no_demos/make.py --runs runs/sweeps/signal_no_demos/trials \
        [--runs runs/sweeps/signal_no_demos_sequence/trials]
    .venv/bin/python docs/results/signal/no_demos/make.py --runs runs/sweeps/signal_few_demos/trials \
        --out docs/results/signal/few_demos

Without demonstrations no arm is expected to reach 0.9 within its budget, so a run is read at fixed
budgets instead of at a success level: its eval success at 50k, 100k and 150k env steps (the mean of the
evaluations within 5,000 steps of it, three at most, for less noise than one 25-episode evaluation), its
mean success over the whole run (the area under the curve divided by the budget) and the env steps to
0.2 and 0.5 (empty where never reached). The runs are copied as ../make.py copies them (its FILES) to
OUT/runs; the tables come from the copies only:
  per_seed.csv   one row per run: arm (use and labels), seed, machine (cpu.txt), the budget figures and
                 what the run applied online (applied.json: online_mean_bonus, online_bonus_sd,
                 online_label_agreement, centring)
  paired.csv     per use and labels, paired by seed: each figure minus the robot alone's and minus the
                 same use's mean-matched controls (decoded minus shuffled_online / constant_matched:
                 the labels' information; oracle minus them: what perfect labels carry); rows
                 "mean of n" give each mean with its 95 % t interval
  curves.png     mean eval success against env steps per arm (thin lines: each seed)
The reference arm is the robot alone (condition none) without demonstrations, the Baseline (the same
demonstrations, no labels) with them. A run that stopped at eval.stop_at_success before a budget keeps its
last three evaluations' mean from there on (it stopped because it had reached the target). Runs decoded by
another closed-loop decoder (closed_loop.json's decoder_fitting: signal_no_demos_sequence) are their own
arm, labels "decoded@watch_sequence"; they are paired with their own controls where those ran
("shuffled_online@watch_sequence") and with the bundle's (on more seeds), and paired.csv's `*_oracle_share` is (decoded - control) / (oracle - control), each the mean over the
seeds both arms have (`oracle_share_seeds`).
Only one CPU model's runs, and one number of demonstrated episodes, are compared (cpu.txt, config.yaml):
make.py stops otherwise.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

HERE = Path(__file__).resolve().parent
# the signal study's loader: its copying, file list and method names, so both tables name arms alike
_spec = importlib.util.spec_from_file_location("signal_make", HERE.parent / "make.py")
signal_make = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(signal_make)
steps_to, t_ci = signal_make.steps_to, signal_make.t_ci

BUDGETS = (50_000, 100_000, 150_000)
FIGURES = ([f"success_at_{b // 1000}k" for b in BUDGETS]
           + ["mean_success", "steps_to_0.2", "steps_to_0.5", "steps_to_0.9"])
REFERENCES = ("alone", "baseline")
CONTROLS = ("shuffled_online", "constant_matched")


def _at(s: np.ndarray, y: np.ndarray, budget: int, stopped: bool = False) -> float:
    if stopped and s[-1] < budget:  # it stopped at the target: its level from there on
        return float(y[-3:].mean())
    near = (s <= budget) & (s > budget - 15_000)  # the (up to) three evaluations ending at the budget
    return float(y[near][-3:].mean()) if s[-1] >= budget - 2_500 and near.any() else float("nan")


def _auc(s: np.ndarray, y: np.ndarray, stopped: bool, budget: int) -> float:
    """Mean success over the run: a run stopped at the target is held at its last three evaluations' mean
    up to the budget (else one that stopped would score less than one that went on)."""
    if len(s) < 2:
        return float("nan")
    if stopped and s[-1] < budget:
        s, y = np.r_[s, budget], np.r_[y, y[-3:].mean()]
    return float(np.trapezoid(y, s) / (s[-1] - s[0]))


def load(committed: Path) -> tuple[pd.DataFrame, dict]:
    rows, curves = [], {}
    for run in sorted(committed.glob("*-s[0-9]*")):
        cfg = yaml.safe_load((run / "config.yaml").read_text())
        res = pd.read_csv(run / "results.csv").sort_values("env_steps")
        s, y = res["env_steps"].to_numpy(float), res["success_rate"].to_numpy(float)
        ap = json.loads((run / "applied.json").read_text()) if (run / "applied.json").is_file() else {}
        cl = json.loads((run / "closed_loop.json").read_text()) if (run / "closed_loop.json").is_file() else {}
        a = cfg["augmentation"]
        alone = a["condition"] in ("none", "baseline")  # a reference arm: no labels
        use = {"none": "alone", "baseline": "baseline", "label_model": "label_model"}.get(a["condition"], "q_bonus")
        stop = float(cfg["eval"].get("stop_at_success", 0.0))
        stopped = stop > 0 and bool(len(y)) and y[-1] >= stop
        budget = int(cfg["total_steps"])
        auc = _auc(s, y, stopped, budget)
        labels = "none" if alone else a["online_labels"]
        if cl.get("decoder_fitting") and labels != "oracle":  # the oracle reads no decoder
            labels = f"{labels}@{cl['decoder_fitting']}"
        n_demos = ("none" if cfg["demos"]["source"] == "none" or a["condition"] == "none"
                   else str(cfg["demos"].get("episodes", 0) or "all"))
        method = ("robot alone (no demonstrations)" if use == "alone" else
                  f"baseline ({n_demos} demonstrated episodes)" if use == "baseline" else signal_make.method_of(cfg, cl))
        rows.append({"use": use, "labels": labels, "method": method,
                     "seed": int(cfg["seed"]), "demonstrations": n_demos,
                     "machine": (run / "cpu.txt").read_text().strip() if (run / "cpu.txt").is_file() else "",
                     **{f"success_at_{b // 1000}k": _at(s, y, b, stopped) for b in BUDGETS},
                     "mean_success": auc, "steps_to_0.2": steps_to(s, y, 0.2), "steps_to_0.5": steps_to(s, y, 0.5),
                     "steps_to_0.9": steps_to(s, y, 0.9),
                     "last_step": int(s[-1]),
                     "online_mean_bonus": ap.get("online_mean_bonus", float("nan")) if not alone else 0.0,
                     "online_bonus_sd": ap.get("online_bonus_sd", float("nan")) if not alone else 0.0,
                     "online_label_agreement": ap.get("online_label_agreement", float("nan")) if not alone else float("nan"),
                     "centring": ap.get("centring", "") if not alone else "none"})
        curves[run.name] = (rows[-1]["use"], rows[-1]["labels"], s, y)
    df = pd.DataFrame(rows)
    if len(df) and df["machine"].nunique() > 1:
        raise SystemExit(f"{committed}: runs from more than one CPU model {sorted(set(df['machine']))}")
    if len(df) and df.loc[df["use"] != "alone", "demonstrations"].nunique() > 1:
        raise SystemExit(f"{committed}: runs with different demonstrations "
                         f"{sorted(set(df.loc[df['use'] != 'alone', 'demonstrations']))}; one table compares one")
    return df, curves


def paired(df: pd.DataFrame) -> pd.DataFrame:
    rows = []
    refs_of = [(r, df[df["use"] == r].set_index("seed")) for r in REFERENCES if (df["use"] == r).any()]
    for (use, labels), g in df[~df["use"].isin(REFERENCES)].groupby(["use", "labels"]):
        g = g.set_index("seed")
        base, _, decoder = labels.partition("@")
        refs = list(refs_of)
        if base in ("decoded", "oracle"):
            for c in CONTROLS:  # the control decoded alike where it exists, and the bundle's (more seeds)
                for name in ([f"{c}@{decoder}"] if decoder else []) + [c]:
                    ctl = df[(df["use"] == use) & (df["labels"] == name)]
                    if len(ctl):
                        refs.append((name, ctl.set_index("seed")))
        for minus, ref in refs:
            seeds = sorted(set(g.index) & set(ref.index))
            if not seeds:
                continue
            d = pd.DataFrame({f: [g.at[k, f] - ref.at[k, f] for k in seeds] for f in FIGURES}, index=seeds)
            for k in seeds:
                rows.append({"use": use, "labels": labels, "minus": minus, "seed": str(k), **d.loc[k].to_dict()})
            mean = {"use": use, "labels": labels, "minus": minus, "seed": f"mean of {len(seeds)}"}
            for f in FIGURES:
                v = d[f].dropna().to_numpy()
                m, h = t_ci(v) if len(v) else (float("nan"), float("nan"))
                mean[f] = float(m)
                mean[f + "_ci95"] = float(h)
            rows.append(mean)
    out = pd.DataFrame(rows)
    for f in FIGURES if len(out) else ():
        out[f + "_oracle_share"] = float("nan")
    if len(out):
        out["oracle_share_seeds"] = float("nan")
    if len(out):  # each decoded arm's share of the oracle's lead over the same control, on the seeds both have
        per = out[~out["seed"].str.startswith("mean")]
        for i, r in out[out["seed"].str.startswith("mean")].iterrows():
            if not r["labels"].startswith("decoded"):
                continue
            d = per[(per["use"] == r["use"]) & (per["labels"] == r["labels"]) & (per["minus"] == r["minus"])]
            o = per[(per["use"] == r["use"]) & (per["labels"] == "oracle") & (per["minus"] == r["minus"])]
            common = sorted(set(d["seed"]) & set(o["seed"]))
            if common:
                d, o = d.set_index("seed").loc[common], o.set_index("seed").loc[common]
                for f in FIGURES:
                    lead = float(o[f].mean())
                    out.at[i, f + "_oracle_share"] = float(d[f].mean()) / lead if abs(lead) > 1e-12 else float("nan")
                out.at[i, "oracle_share_seeds"] = len(common)
    return out


def figure(curves: dict, path: Path, title: str = "no demonstrations") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    arms = sorted({(u, lab) for u, lab, _, _ in curves.values()})
    uses = sorted({u for u, _ in arms} - set(REFERENCES))
    fig, axes = plt.subplots(1, max(len(uses), 1), figsize=(6 * max(len(uses), 1), 4.2), squeeze=False, sharey=True)
    colours = {"none": "black", "decoded@watch_sequence": "tab:purple", "oracle": "tab:green", "decoded": "tab:blue", "shuffled_online": "tab:orange",
               "constant_matched": "tab:red"}
    grid = np.arange(5_000, 150_001, 5_000)
    for ax, use in zip(axes[0], uses or ["alone"]):
        for u, lab in arms:
            if u not in (use, *REFERENCES):
                continue
            ys = [np.interp(grid, s, y, right=np.nan) for uu, ll, s, y in curves.values() if (uu, ll) == (u, lab)]
            for y in ys:
                ax.plot(grid / 1e3, y, color=colours.get(lab, "grey"), lw=0.6, alpha=0.35)
            ax.plot(grid / 1e3, np.nanmean(ys, axis=0), color=colours.get(lab, "grey"), lw=2,
                    label=f"{'robot alone' if u == 'alone' else 'Baseline' if u == 'baseline' else lab} ({len(ys)})")
        ax.set_title(f"{title}: {use}")
        ax.set_xlabel("env steps (k)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0][0].set_ylabel("eval success (25 episodes)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", action="append", default=[], help="a sweep's trials folder (repeatable)")
    ap.add_argument("--out", default=str(HERE), help="copy the runs to OUT/runs and write the tables in OUT")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    signal_make.COMMITTED = out / "runs"
    for src in args.runs:
        if not Path(src).is_dir():
            raise SystemExit(f"--runs {src}: not a folder")
        signal_make.copy_runs(Path(src))
    df, curves = load(out / "runs")
    if df.empty:
        raise SystemExit(f"no finished runs in {out / 'runs'}")
    df = df.sort_values(["use", "labels", "seed"])
    df.round(4).to_csv(out / "per_seed.csv", index=False)
    p = paired(df)
    p.round(4).to_csv(out / "paired.csv", index=False)
    demos = sorted(set(df.loc[df["use"] != "alone", "demonstrations"]) or {"none"})[0]
    figure(curves, out / "curves.png", "no demonstrations" if demos == "none" else f"{demos} demonstrated episodes")
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(df[["use", "labels", "seed"] + FIGURES + ["online_mean_bonus"]].to_string(index=False))
        if len(p):
            print(p[p["seed"].str.startswith("mean")].to_string(index=False))


if __name__ == "__main__":
    main()
