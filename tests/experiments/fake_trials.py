"""Fake trial functions for the runner-mechanics tests (no env, no torch: fast and deterministic).

Each has run_trial's signature, writes what a real trial writes (status.json,
results.parquet per "evaluation"), checkpoints its progress so a rerun
resumes, and appends one line per call to ``calls.txt`` in its trial dir.
"""

from __future__ import annotations

import json
import os
import time

import pandas as pd

from neuroloop_nodes.experiments.store import ResultsStore, atomic_write_text

SLEEP = float(os.environ.get("FAKE_TRIAL_SLEEP", "0.05"))


def _curve(trial, i):
    bonus = {"baseline": 0.0, "q_augmentation": 0.1, "all": 0.05}.get(trial.f["condition"], 0.0)
    return min(1.0, 0.1 * i + bonus + 0.01 * (trial.seed % 3))


def slow_trial(trial, root, demos=None, attempt=1, **kw):
    store = ResultsStore(root)
    d = store.trial_dir(trial.name)
    d.mkdir(parents=True, exist_ok=True)
    ck = d / "fake_ckpt.json"
    start = json.loads(ck.read_text())["i"] if ck.is_file() else 0
    with open(d / "calls.txt", "a") as fh:
        fh.write(f"attempt={attempt} start={start} pid={os.getpid()}\n")
    store.write_status(trial.name, status="running", attempt=attempt)
    every, total = trial.config["eval"]["every_steps"], trial.config["total_steps"]
    n = total // every + 1
    rows = [] if start == 0 else pd.read_parquet(store.results_path(trial.name)).to_dict("records")
    for i in range(start, n):
        time.sleep(SLEEP)
        rows.append({"run": trial.name, "env_steps": i * every, "success_rate": _curve(trial, i), "seed": trial.seed})
        store.write_trial_results(trial.name, pd.DataFrame(rows), {"trial": trial.row()})
        # atomic like a real trial's checkpoint: the lost-node test kills workers mid-write
        atomic_write_text(ck, json.dumps({"i": i + 1}))
    store.write_status(trial.name, status="done", attempt=attempt, wall_s=SLEEP * n, env_steps=total, train_wall_s=SLEEP * n)
    return {"trial": trial.name, "status": "done", "rows": rows, "attempt": attempt, "wall_s": SLEEP * n,
            "final_success": rows[-1]["success_rate"], "resumed_from": start * every if start else None}


def crash_first_attempt(trial, root, demos=None, attempt=1, **kw):
    """The worker process dies hard (os._exit) on the first attempt of q_augmentation trials."""
    if attempt == 1 and trial.f["condition"] == "q_augmentation":
        os._exit(3)
    return slow_trial(trial, root, demos, attempt, **kw)


def always_fails(trial, root, demos=None, attempt=1, **kw):
    """`all` trials raise every time (reported as a failed payload, like run_trial does)."""
    if trial.f["condition"] == "all":
        store = ResultsStore(root)
        store.write_status(trial.name, status="failed", attempt=attempt, error="RuntimeError: boom")
        return {"trial": trial.name, "status": "failed", "error": "RuntimeError: boom", "traceback": "tb", "rows": [],
                "attempt": attempt}
    return slow_trial(trial, root, demos, attempt, **kw)
