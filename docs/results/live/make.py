"""Tables and figure of the live-loop study from its runs (docs/results/live/README.md).

    .venv/bin/python docs/results/live/make.py [--runs DIR]     # default: docs/results/live/runs

Two studies (STUDIES), each four arms: the binary rule with participant 001 (run directories ARM-sSEED)
and the continuous rule with participant 005 (cont-ARM-sSEED). Each run directory (written by run.sh) holds results.csv (one row per
evaluation), closed_loop.json (what the loop applied), time.txt (/usr/bin/time: wall and CPU seconds)
and machine.txt. Writes here:
- runs.csv: online_feedback, seed, machine, steps_to_0.5, steps_to_0.9, wall_s_to_0.9, success_at_130k, study;
- details.csv: the same runs with CPU seconds, the last evaluation, windows and their balanced accuracy
  (binary) or their decoded error's correlation with the true one (continuous);
- paired.csv: per study, each arm minus off, and decoded minus shuffled, per seed and as a mean with a paired
  95 % t interval;
- live.png: the learning curves, one panel per study.
Steps to a level are interpolated between the two evaluations around its first crossing.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

HERE = Path(__file__).resolve().parent
ARMS = ("off", "decoded", "shuffled", "oracle")
# study -> (run-directory prefix, what it is)
STUDIES = {"binary_001": ("", "binary outcome feedback, participant 001, Q bonus also on relabelled goals"),
           "continuous_005": ("cont-", "continuous action-error feedback, participant 005, Q bonus on kept goals only")}


def steps_to(df: pd.DataFrame, level: float) -> float:
    s, x = df["success_rate"].to_numpy(float), df["env_steps"].to_numpy(float)
    hit = np.flatnonzero(s >= level)
    if not hit.size:
        return float("nan")
    i = int(hit[0])
    if i == 0:
        return float(x[0])
    return float(x[i - 1] + (level - s[i - 1]) * (x[i] - x[i - 1]) / (s[i] - s[i - 1]))


def at_steps(df: pd.DataFrame, steps: int) -> float:
    """Success at the evaluation at ``steps`` env steps; after a run stopped at 0.9 before it, that value."""
    row = df[df["env_steps"] == steps]
    if len(row):
        return float(row["success_rate"].iloc[0])
    return float(df["success_rate"].iloc[-1]) if df["env_steps"].max() < steps and df["success_rate"].iloc[-1] >= 0.9 \
        else float("nan")


def load(runs: Path) -> pd.DataFrame:
    rows = []
    for d in sorted(p for p in runs.iterdir() if (p / "results.csv").is_file()):
        m = re.fullmatch(r"(cont-)?(.+)-s(\d+)", d.name)
        if not m or m.group(2) not in ARMS:
            continue
        study = next(k for k, (prefix, _) in STUDIES.items() if prefix == (m.group(1) or ""))
        df = pd.read_csv(d / "results.csv")
        cl = json.loads((d / "closed_loop.json").read_text()) if (d / "closed_loop.json").is_file() else {}
        t = dict(zip(*[iter((d / "time.txt").read_text().split())] * 2)) if (d / "time.txt").is_file() else {}
        reached = df["success_rate"].iloc[-1] >= 0.9
        wall = float(df["wall_s"].iloc[-1]) if reached else float("nan")
        cpu = float(t["user_s"]) + float(t["sys_s"]) if t and reached else float("nan")
        rows.append({"online_feedback": m.group(2), "seed": int(m.group(3)),
                     "machine": (d / "machine.txt").read_text().strip() if (d / "machine.txt").is_file() else "",
                     "steps_to_0.5": steps_to(df, 0.5), "steps_to_0.9": steps_to(df, 0.9),
                     "wall_s_to_0.9": wall, "success_at_130k": at_steps(df, 130000), "cpu_s_to_0.9": cpu,
                     "last_env_steps": int(df["env_steps"].iloc[-1]), "last_success": float(df["success_rate"].iloc[-1]),
                     "windows": cl.get("windows"), "feedback_applied": cl.get("feedback_applied"),
                     "window_balanced_accuracy": cl.get("window_balanced_accuracy"),
                     "window_error_r": cl.get("window_error_r"), "study": study, "dir": d.name})
    order = {**{a: i for i, a in enumerate(ARMS)}, **{s: i for i, s in enumerate(STUDIES)}}
    return pd.DataFrame(rows).sort_values(["study", "online_feedback", "seed"], key=lambda c: c.map(order)
                                          if c.name in ("online_feedback", "study") else c)


def paired(df: pd.DataFrame) -> pd.DataFrame:
    return pd.concat([paired_one(df[df["study"] == s]).assign(study=s) for s in STUDIES if (df["study"] == s).any()],
                     ignore_index=True)


def paired_one(df: pd.DataFrame) -> pd.DataFrame:
    out = []
    for arm, ref in [(a, "off") for a in ARMS[1:]] + [("decoded", "shuffled")]:  # the last: the labels' information
        base = df[df["online_feedback"] == ref].set_index("seed")
        a = df[df["online_feedback"] == arm].set_index("seed")
        seeds = sorted(set(a.index) & set(base.index))
        for col in ("steps_to_0.5", "steps_to_0.9", "cpu_s_to_0.9"):
            d = np.array([a.loc[s, col] - base.loc[s, col] for s in seeds], float)
            ok = np.isfinite(d)
            row = {"arm": arm, "minus": ref, "quantity": col, "seeds": " ".join(str(s) for s, k in zip(seeds, ok) if k),
                   "per_seed": " ".join(f"{v:+.0f}" for v in d[ok]), "mean": float(d[ok].mean()) if ok.any() else np.nan}
            if ok.sum() >= 2:
                half = stats.t.ppf(0.975, ok.sum() - 1) * d[ok].std(ddof=1) / np.sqrt(ok.sum())
                row["ci_low"], row["ci_high"] = row["mean"] - half, row["mean"] + half
            out.append(row)
    return pd.DataFrame(out)


def figure(runs: Path, df: pd.DataFrame, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {"off": "0.3", "decoded": "tab:blue", "shuffled": "tab:orange", "oracle": "tab:green"}
    studies = [s for s in STUDIES if (df["study"] == s).any()]
    fig, axes = plt.subplots(1, len(studies), figsize=(6.5 * len(studies), 4), sharey=True, squeeze=False)
    for ax, study in zip(axes[0], studies):
        sd = df[df["study"] == study]
        for _, r in sd.iterrows():
            c = pd.read_csv(runs / r["dir"] / "results.csv")
            first = r["seed"] == sd[sd.online_feedback == r["online_feedback"]].seed.min()
            ax.plot(c["env_steps"] / 1000, c["success_rate"], color=colours[r["online_feedback"]], alpha=0.7, lw=1.2,
                    label=r["online_feedback"] if first else None)
        ax.axhline(0.9, color="0.6", ls=":", lw=1)
        ax.set_xlabel("env steps (thousands; 25,950 injected first)")
        ax.set_title(STUDIES[study][1], fontsize=9)
        ax.legend(loc="lower right")
    axes[0][0].set_ylabel("eval success (25 episodes)")
    fig.suptitle("Closed loop with the causal participant: online feedback off / decoded / shuffled / oracle", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", default=str(HERE / "runs"))
    a = ap.parse_args()
    runs = Path(a.runs)
    df = load(runs)
    cols = ["online_feedback", "seed", "machine", "steps_to_0.5", "steps_to_0.9", "wall_s_to_0.9", "success_at_130k",
            "study"]
    df[cols].to_csv(HERE / "runs.csv", index=False, float_format="%.1f")
    df.drop(columns=["dir"]).to_csv(HERE / "details.csv", index=False, float_format="%.3f")
    p = paired(df)
    p.to_csv(HERE / "paired.csv", index=False, float_format="%.1f")
    figure(runs, df, HERE / "live.png")
    print(df[cols + ["cpu_s_to_0.9", "window_balanced_accuracy", "window_error_r"]].to_string(index=False))
    print(p.to_string(index=False))


if __name__ == "__main__":
    main()
