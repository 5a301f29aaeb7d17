"""Runner mechanics (fake trials) and one real tiny sweep through the real Trainer, report included."""

import json
import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest
import yaml

from neuroloop_nodes.experiments.runner import RunnerBusy, run_sweep
from neuroloop_nodes.experiments.store import ResultsStore, read_parquet_meta

from .conftest import REPO
from .fake_trials import always_fails, crash_first_attempt, slow_trial


def _cli(args, env_extra=None, **kw):
    env = dict(os.environ, PYTHONPATH=f"{REPO}{os.pathsep}{REPO / 'neuroloop_nodes'}", **(env_extra or {}))
    return subprocess.Popen([sys.executable, "-m", "neuroloop_nodes.experiments.sweep_cli", *args], env=env, cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def test_resume_after_killed_runner(tmp_path, fake_sweep):
    sweep = tmp_path / "fake.yaml"
    d = fake_sweep.to_dict()
    d["base"]["total_steps"] = 2400  # 13 "evaluations" of 0.15 s: ~2 s per trial
    sweep.write_text(yaml.safe_dump(d))
    out = tmp_path / "out"
    args = ["run", "--sweep", str(sweep), "--out", str(out), "--workers", "2", "--no-report",
            "--trial-fn", "tests.experiments.fake_trials:slow_trial"]
    p = _cli(args, {"FAKE_TRIAL_SLEEP": "0.15"}, start_new_session=True)
    store = ResultsStore(out / "fake")
    names = [t.name for t in fake_sweep.trials()]
    deadline = time.time() + 60
    def part_way():
        return [n for n in names if not store.is_done(n) and (store.trial_dir(n) / "fake_ckpt.json").is_file()]

    while time.time() < deadline and (sum(store.is_done(n) for n in names) < 2 or not part_way()):
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGKILL)  # the runner and its workers, mid-sweep
    p.communicate()
    done_before = {n for n in names if store.is_done(n)}
    assert 2 <= len(done_before) < len(names)
    partial = [n for n in names if n not in done_before and (store.trial_dir(n) / "fake_ckpt.json").is_file()]
    assert partial, "some trial should have been killed part-way"
    p = _cli(args, {"FAKE_TRIAL_SLEEP": "0.01"})
    stdout, stderr = p.communicate(timeout=120)
    assert p.returncode == 0, stderr
    outcome = json.loads(stdout.strip().splitlines()[-1])
    assert outcome["complete"] and outcome["skipped"] == len(done_before)
    assert outcome["done"] == len(names) - len(done_before)
    for n in done_before:  # finished trials were not run again
        assert len((store.trial_dir(n) / "calls.txt").read_text().splitlines()) == 1
    for n in partial:  # half-finished trials continued from their checkpoint
        calls = (store.trial_dir(n) / "calls.txt").read_text().splitlines()
        assert len(calls) == 2 and "start=0" not in calls[1]
    res = store.collect()
    assert set(res["trial"]) == set(names)
    for n, g in res.groupby("trial"):  # every evaluation once, none duplicated by the resume
        assert g["env_steps"].tolist() == list(range(0, 2401, 200)), n
    assert (out / "fake" / "results.parquet").is_file()
    assert "finished (skipped)" in (out / "fake" / "runner.log").read_text()


def test_crashed_worker_is_retried_and_reported(tmp_path, fake_sweep):
    out = run_sweep(fake_sweep, tmp_path, workers=2, retries=1, trial_fn=crash_first_attempt)
    assert out.complete and len(out.done) == 6
    retried = {n for n in out.retried}
    assert {n for n in retried if n.startswith("q_augmentation")} == {t.name for t in fake_sweep.trials()
                                                                     if t.f["condition"] == "q_augmentation"}
    log = (tmp_path / "fake" / "runner.log").read_text()
    assert "worker process died" in log or "pool broke" in log


def test_trial_failing_every_attempt_is_reported_not_fatal(tmp_path, fake_sweep):
    out = run_sweep(fake_sweep, tmp_path, workers=0, retries=2, trial_fn=always_fails)
    assert not out.complete and len(out.done) == 4
    assert set(out.failed) == {t.name for t in fake_sweep.trials() if t.f["condition"] == "all"}
    store = ResultsStore(tmp_path / "fake")
    st = store.status(next(iter(out.failed)))
    assert st["status"] == "failed" and st["attempt"] == 3 and "boom" in st["error"]
    # a rerun tries only the failed ones again
    again = run_sweep(fake_sweep, tmp_path, workers=0, retries=0, trial_fn=slow_trial)
    assert again.complete and len(again.skipped) == 4 and len(again.done) == 2


def test_one_runner_per_sweep_directory(tmp_path, fake_sweep):
    import fcntl

    (tmp_path / "fake").mkdir()
    with open(tmp_path / "fake" / ".runner.lock", "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(RunnerBusy):
            run_sweep(fake_sweep, tmp_path, workers=0, trial_fn=slow_trial)


def test_ray_runner_local_cluster(tmp_path, fake_sweep):
    pytest.importorskip("ray")
    out = run_sweep(fake_sweep, tmp_path, ray_address="local", trial_fn=slow_trial)
    assert out.complete and len(out.done) == 6
    assert set(ResultsStore(tmp_path / "fake").collect()["trial"]) == {t.name for t in fake_sweep.trials()}


TINY = {
    "name": "tiny", "seeds": [0, 1],
    "description": "two conditions, real Trainer, synthetic data, tiny budget",
    "base": {"total_steps": 2400, "torch_threads": 1, "checkpoint_every_steps": 1000,
             "ddpg": {"actor_hidden": [16], "critic_hidden": [16], "batch_size": 16},
             "schedule": {"unit": "steps", "every": 200, "gradient_steps": 2}, "replay": {"capacity": 20000},
             "eval": {"every_steps": 600, "n_episodes": 2}},
    "dataset": {"synthetic": {"n_passive": 3, "n_active": 0, "session_minutes_min": 0.9, "session_minutes_max": 1.1,
                              "seed": 3}},
    "studies": {"main": {"condition": ["baseline", "q_augmentation"]},
                "noise": {"condition": "q_augmentation", "noise_tau": [0.0, 0.5]}},
}


@pytest.mark.timeout(120)
def test_real_tiny_sweep_through_the_trainer_and_report(tmp_path):
    from neuroloop_nodes.experiments.report import build_report
    from neuroloop_nodes.experiments.sweep import SweepSpec

    spec = SweepSpec.from_dict(TINY)
    out = run_sweep(spec, tmp_path, workers=0)
    assert out.complete and len(out.done) == 6, out.failed
    root = tmp_path / "tiny"
    store = ResultsStore(root)
    assert sorted(p.name for p in (root / "demos").iterdir()) == ["passive-ternary-decode0.npz"]
    res = store.collect()
    assert set(res["trial"]) == {t.name for t in spec.trials()}
    q = res[res["trial"] == "q_augmentation-ternary-passive-tau0-ft0-beta1-s0"]
    assert q["env_steps"].max() >= 2400 and q["injected_steps"].max() > 0 and q["updates"].max() > 0
    assert not (store.trial_dir(q["trial"].iloc[0]) / "checkpoint.pt").exists()  # removed when done
    meta = read_parquet_meta(store.results_path(q["trial"].iloc[0]))
    assert meta["config"]["augmentation"]["condition"] == "q_augmentation"
    assert meta["provenance"]["packages"]["torch"].startswith("2.13") and "git_revision" in meta["provenance"]
    # the noisy trial saw other labels than the clean one (same episodes)
    md = build_report(root, tmp_path / "report")
    text = md.read_text()
    assert "SYNTHETIC" in text and "2 seeds" in text and "Paired comparisons" in text
    assert (tmp_path / "report" / "curves_ternary.png").stat().st_size > 5000
    assert (tmp_path / "report" / "noise_ablation.png").is_file()
    from neuroloop_nodes.agent.cpu import cpu_model

    rows = pd.read_csv(tmp_path / "report" / "trials.csv")  # each trial's CPU in its row
    assert set(rows["cpu"]) == {cpu_model()} and (rows["cpu_s"] > 0).all() and rows["wall_s"].notna().all()
    assert f"every trial ran on **{cpu_model()}** (6 trials" in text
    comps = pd.read_csv(tmp_path / "report" / "comparisons.csv")
    assert set(comps["metric"]) == {"steps_to_0.5", "steps_to_0.8", "steps_to_0.9", "auc", "final"}
    again = run_sweep(spec, tmp_path, workers=0)  # everything finished: nothing reruns
    assert len(again.skipped) == 6 and not again.done


def test_real_trial_resumes_from_the_checkpoint_a_stopped_attempt_left(tmp_path):
    """run_trial on the real Trainer: an attempt that stopped part-way leaves checkpoint.pt; the next continues it."""
    import dataclasses

    from neuroloop_nodes.experiments.sweep import SweepSpec
    from neuroloop_nodes.experiments.trial import run_trial

    spec = SweepSpec.from_dict({**TINY, "seeds": [0], "studies": {"m": {"condition": "none"}},
                                "base": {**TINY["base"], "total_steps": 1200}})
    (trial,) = spec.trials()
    half = dataclasses.replace(trial, config={**trial.config, "total_steps": 600})  # stands in for a kill at 600
    p = run_trial(half, tmp_path, keep_checkpoint=True)
    assert p["status"] == "done" and (tmp_path / "trials" / trial.name / "checkpoint.pt").is_file()
    p = run_trial(trial, tmp_path, attempt=2)
    assert p["status"] == "done" and p["resumed_from"] >= 600, p.get("error")
    res = pd.read_parquet(ResultsStore(tmp_path).results_path(trial.name))
    assert res["env_steps"].tolist() == sorted(set(res["env_steps"])) and res["env_steps"].max() >= 1200
    assert ResultsStore(tmp_path).status(trial.name)["resumed_from"] >= 600


def test_changed_configuration_is_rerun_not_skipped(tmp_path, fake_sweep):
    from neuroloop_nodes.experiments.sweep import SweepSpec

    out = run_sweep(fake_sweep, tmp_path, workers=0, trial_fn=slow_trial)
    assert out.complete
    store = ResultsStore(tmp_path / "fake")
    for t in fake_sweep.trials():  # as run_trial records it
        store.write_status(t.name, config_hash=t.config_hash)
    d = fake_sweep.to_dict()
    d["base"]["schedule"] = {"gradient_steps": 3}
    changed = SweepSpec.from_dict(d)
    assert [t.name for t in changed.trials()] == [t.name for t in fake_sweep.trials()]  # same names
    again = run_sweep(changed, tmp_path, workers=0, trial_fn=slow_trial)
    assert not again.skipped and len(again.done) == 6
    assert "sweep changed" in (tmp_path / "fake" / "runner.log").read_text()
