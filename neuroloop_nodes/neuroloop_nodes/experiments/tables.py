"""Fixed-column result tables of the effect and parity studies (issue "The effect, shown").

``per_seed_table`` turns a sweep's per-trial summaries into
``condition,labels,seed,steps_to_0.5,steps_to_0.9,final_success``;
``parity_table`` turns run directories (each with a trainer ``results.csv``)
into ``implementation,condition,seed,steps_to_0.1,steps_to_0.3,steps_to_0.5,
success_at_500k``. Effect steps are where the success curve first reaches the
level, interpolated between evaluations as ``stats.steps_to`` does; parity
steps are the first evaluation at or above the level (how the reference runs
were read). Empty where never reached; injected steps count, as in the paper.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["EFFECT_COLUMNS", "PARITY_COLUMNS", "per_seed_table", "parity_row", "first_reach", "success_at"]

EFFECT_COLUMNS = ["condition", "labels", "seed", "steps_to_0.5", "steps_to_0.9", "final_success"]
PARITY_COLUMNS = ["implementation", "condition", "seed", "steps_to_0.1", "steps_to_0.3", "steps_to_0.5",
                  "success_at_500k"]


def _int_or_none(v):
    try:
        return None if v is None or not np.isfinite(float(v)) else int(round(float(v)))
    except (TypeError, ValueError):
        return None


def success_at(steps, success, at: float) -> float | None:
    """Success of the last evaluation at or before ``at`` env steps (None if the run is shorter)."""
    steps, success = np.asarray(steps, float), np.asarray(success, float)
    if len(steps) == 0 or steps.max() < at:
        return None
    return float(success[steps <= at][-1])


def per_seed_table(summ: pd.DataFrame) -> pd.DataFrame:
    """``condition,labels,seed,steps_to_0.5,steps_to_0.9,final_success`` from
    ``stats.seed_summaries``; ``labels`` is ``none`` where no neural signal is used.
    (Lossy for sweeps with several granularities or tasks: ``trials.csv`` has all.)"""
    rows = []
    for _, r in summ.iterrows():
        cond = r["condition"]
        lab = r.get("labels")
        lab = "none" if cond in ("none", "baseline") or not isinstance(lab, str) or not lab else lab
        rows.append({"condition": cond, "labels": lab, "seed": int(r["seed"]),
                     "steps_to_0.5": _int_or_none(r.get("steps_to_0.5")),
                     "steps_to_0.9": _int_or_none(r.get("steps_to_0.9")), "final_success": float(r["final"])})
    df = pd.DataFrame(rows, columns=EFFECT_COLUMNS)
    for c in ("steps_to_0.5", "steps_to_0.9"):
        df[c] = df[c].astype("Int64")
    return df.sort_values(["condition", "labels", "seed"]).reset_index(drop=True)


def first_reach(steps, success, level: float) -> float:
    """The first evaluation's env step with success >= level (NaN if never); no interpolation,
    as the reference runs were read."""
    steps, success = np.asarray(steps, float), np.asarray(success, float)
    hit = np.nonzero(success >= level - 1e-12)[0]
    return float(steps[hit[0]]) if len(hit) else float("nan")


def parity_row(implementation: str, condition: str, seed: int, results_csv: str | Path) -> dict:
    df = pd.read_csv(results_csv).sort_values("env_steps")
    s, y = df["env_steps"].to_numpy(), df["success_rate"].to_numpy()
    return {"implementation": implementation, "condition": condition, "seed": int(seed),
            **{f"steps_to_{lv}": _int_or_none(first_reach(s, y, lv)) for lv in (0.1, 0.3, 0.5)},
            "success_at_500k": success_at(s, y, 500_000)}
