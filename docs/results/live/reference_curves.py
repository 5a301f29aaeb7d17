"""Write neuroloop_nodes/config/reference_curves.yaml: the curves the report page draws beside a run's own.

- "feedback off": the live study's off arm (docs/results/live, continuous study): ./nl up's learner
  settings with the demonstrations injected and no online feedback;
- "tuned Baseline": the signal study's strongest Baseline (docs/results/signal, 0.05 gradient
  steps per env step, the demonstrations without any neural signal), and the same arm of its
  replicate on AVX2-only EPYCs (docs/results/signal/replicate_avx2): a run takes the one of its CPU.

Each is the median over its seeds of the evaluation success at every 5,000 env steps. Every run
stopped at its first evaluation at or above 0.9, so after that a seed counts as its last value
(it had reached 0.9). Usage: .venv/bin/python docs/results/live/reference_curves.py
"""

from __future__ import annotations

import argparse
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[2]
OUT = REPO / "neuroloop_nodes" / "config" / "reference_curves.yaml"
GRID = np.arange(0, 200_001, 5_000)


def curve(run_dirs: list[Path]) -> dict:
    rows, steps_09, machines = [], [], set()
    for d in run_dirs:
        df = pd.read_csv(d / "results.csv")
        s = pd.Series(df["success_rate"].to_numpy(float), index=df["env_steps"].to_numpy(int))
        s = s[~s.index.duplicated(keep="last")].reindex(sorted(set(s.index) | set(GRID))).ffill().fillna(0.0)
        rows.append(s.loc[GRID].to_numpy())
        hit = df.loc[df["success_rate"] >= 0.9, "env_steps"]
        steps_09.append(int(hit.min()) if len(hit) else None)
        machines.add((d / "machine.txt").read_text().strip())
    m = np.vstack(rows)
    return {"seeds": len(run_dirs), "machine": ", ".join(sorted(machines)),
            "env_steps": GRID.tolist(), "median_success": np.round(np.median(m, axis=0), 3).tolist(),
            "min_success": np.round(m.min(axis=0), 3).tolist(), "max_success": np.round(m.max(axis=0), 3).tolist(),
            "first_eval_at_0.9": steps_09,
            "median_first_eval_at_0.9": int(np.median([s for s in steps_09 if s is not None]))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(OUT))
    a = ap.parse_args()
    live = sorted((HERE / "runs").glob("cont-off-s*"), key=lambda p: int(p.name.rsplit("s", 1)[1]))
    base = sorted((REPO / "docs/results/signal/runs").glob("baseline-u0.05-s*"), key=lambda p: int(p.name.rsplit("s", 1)[1]))
    avx2 = sorted((REPO / "docs/results/signal/replicate_avx2/runs").glob("baseline-passive-ft0-s*"),
                  key=lambda p: int(p.name.rsplit("s", 1)[1]))
    commit = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    doc = {
        "written_by": "docs/results/live/reference_curves.py" + (f" at {commit}" if commit else ""),
        "note": "median evaluation success (25 episodes every 5,000 env steps, injected steps included) over "
                "seeds; each run stopped at its first evaluation >= 0.9 and counts as its last value after it",
        "curves": {
            "feedback_off": {"label": "feedback off (live study)", "source": "docs/results/live (continuous study, off)",
                             **curve(live)},
            "tuned_baseline": {"label": "tuned Baseline (no neural signal)",
                               "source": "docs/results/signal (Baseline, 0.05 gradient steps per env step)",
                               **curve(base)},
            # the same arm on AVX2-only EPYCs (the replicate of section 5): a run there compares with it
            "tuned_baseline_avx2": {"kind": "tuned_baseline", "label": "tuned Baseline (no neural signal)",
                                    "source": "docs/results/signal/replicate_avx2 (Baseline, 0.05 gradient steps per env step)",
                                    **curve(avx2)},
        },
    }
    Path(a.out).write_text("# Written by docs/results/live/reference_curves.py from the committed runs; do not edit.\n"
                           + yaml.safe_dump(doc, sort_keys=False, width=200, default_flow_style=None))
    print(a.out)


if __name__ == "__main__":
    main()
