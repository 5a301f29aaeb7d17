"""One trial: its demonstrations, the in-process Trainer, its results.

Demonstrations are decoded once per sweep for each (task, granularity) with
the cross-fitted decoders (``decoders.crossfit.decode_demonstrations``, seed
``decode_seed``, no noise) and cached as a file of plain arrays under ``demos/`` (data/pairs_file.py). Each
trial then applies its own decoder noise with the data side's noise
functions (``decoders.noise``), exactly as ``decode_demonstrations`` does
(classifiers: label flips with probability tau; regressor: Gaussian noise of
std tau on the error estimate), seeded by (decode_seed, trial seed), so the
noise ablation uses common random numbers across tau (the flips at tau = 0.2
are a subset of those at 0.4) and varies with the RL seed. Decoding once
instead of per trial is what keeps a sweep's cost in the learner.

``run_trial`` is what a worker process (or a Ray task) executes. It resumes
from the trial's ``checkpoint.pt`` when a previous attempt left one, writes
``status.json`` and a per-evaluation ``results.parquet``, catches every
exception (the runner decides about retries) and returns a small payload
(status, error, rows) so a driver on another machine can store the results.
"""

from __future__ import annotations

import json
import os
import resource
import socket
import threading
import time
import traceback
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from neuroloop_nodes.agent.cpu import cpu_model, cpu_name
from neuroloop_nodes.agent.demos import expert_demonstrations
from neuroloop_nodes.configbase import ConfigError
from neuroloop_nodes.data.features import NormaliserSpec
from neuroloop_nodes.data.loader import SYNTHETIC_MARKER
from neuroloop_nodes.data.pairs_file import load_pairs, save_pairs
from neuroloop_nodes.decoders.noise import apply_noise as _apply
from neuroloop_nodes.decoders.training import train_per_participant
from neuroloop_nodes.defaults import CALIBRATION_EPISODES
from neuroloop_nodes.experiments.store import ResultsStore, atomic_write_text, provenance
from neuroloop_nodes.experiments.sweep import SweepSpec, Trial
from neuroloop_nodes.loop.feedback import ClosedLoopConfig

__all__ = ["demos_key", "prepare_dataset", "prepare_demos", "prepare_closed_loop", "load_trial_demos", "run_trial"]


def demos_key(trial: Trial) -> tuple[str, str] | None:
    """(task, granularity) of the decoded demonstrations a trial injects (None: injects nothing)."""
    cfg = trial.config
    if cfg["demos"]["source"] == "none":
        return None
    return cfg["demos"]["task"], cfg["demos"]["granularity"]


def demos_file(store: ResultsStore, key: tuple[str, str], decode_seed: int, demos=None) -> Path:
    """The decoded demonstrations of one (task, granularity); ``demos`` (the base's DemoConfig) names the
    fitting mode, decoder and normaliser in the file unless they are the defaults (crossfit, mlp, none)."""
    how = "" if demos is None or (demos.fitting, demos.decoder, demos.normaliser) == ("crossfit", "mlp", "none") \
        else f"-{demos.fitting}-{demos.decoder}-{demos.normaliser}"
    return store.demos_dir / f"{key[0]}-{key[1]}-decode{decode_seed}{how}.npz"


def prepare_dataset(spec: SweepSpec, store: ResultsStore, log=print) -> Path | None:
    """Generate the sweep's synthetic dataset once (dataset.synthetic); return the dataset dir."""
    kind, arg = next(iter(spec.dataset.items()))
    if kind == "dir":
        return Path(arg)
    if kind == "expert":
        return None
    # lazy: data.synthetic loads scipy; importing this module does not
    from neuroloop_nodes.data.synthetic import SyntheticConfig, generate_dataset

    out = store.dataset_dir
    if (out / SYNTHETIC_MARKER).is_file():
        return out
    t = time.perf_counter()
    meta = generate_dataset(out, SyntheticConfig.from_dict(arg or {}), workers=None)
    log(f"generated synthetic dataset in {time.perf_counter() - t:.1f} s ({meta['env_steps']} env steps) -> {out}")
    return out


def prepare_demos(spec: SweepSpec, store: ResultsStore, trials: list[Trial], log=print) -> dict:
    """Decode (or roll out) each needed (task, granularity) once; returns {key: file path}."""
    keys = sorted({k for t in trials if (k := demos_key(t)) is not None})
    if not keys:
        return {}
    store.demos_dir.mkdir(parents=True, exist_ok=True)
    kind, arg = next(iter(spec.dataset.items()))
    data_dir = prepare_dataset(spec, store, log) if kind != "expert" else None
    out = {}
    for key in keys:
        how = spec.base_config().demos  # base.demos: fitting, decoder, normaliser of every trial's decoding
        path = demos_file(store, key, spec.decode_seed, how)
        out[key] = path
        if path.is_file():
            continue
        t = time.perf_counter()
        task, gran = key
        if kind == "expert":
            base = spec.base_config()
            pairs = expert_demonstrations(int((arg or {}).get("n_episodes", 40)), gran, spec.decode_seed,
                                          base.env_id, base.max_episode_steps,
                                          label_noise=float((arg or {}).get("label_noise", 0.25)))
        else:
            # lazy: decoders.crossfit loads sklearn and scipy; importing this module does not
            from neuroloop_nodes.decoders.crossfit import decode_demonstrations

            pairs = decode_demonstrations(data_dir, task, gran, noise_tau=0.0, seed=spec.decode_seed,
                                          fitting=how.fitting, decoder=how.decoder,
                                          normaliser=NormaliserSpec(how.normaliser))
        save_pairs(path, pairs)
        n = sum(ep.n_steps for ep, _ in pairs)
        log(f"demonstrations {task}/{gran}: {len(pairs)} episodes, {n} steps, {time.perf_counter() - t:.1f} s -> {path.name}")
    return out


def prepare_closed_loop(spec: SweepSpec, store: ResultsStore, trials: list[Trial], log=print) -> dict | None:
    """The ``closed_loop`` settings of the trials with online feedback, with the decoder artifact
    their participant's windows are decoded by: the section's ``decoder``, else a per-participant
    bundle fitted once per sweep (decoders/per_participant.py: calibrated, shrinkage LDA members, as
    ``./nl up`` fits it) in ``decoders/``. None when no trial has online feedback."""
    keys = sorted({(t.config["demos"]["task"], t.config["demos"]["granularity"]) for t in trials
                   if t.online_feedback != "none"})
    if not keys:
        return None
    if len(keys) > 1:
        raise ConfigError(f"{spec.source or spec.name}: the trials with online feedback use {keys} (task, "
                          "granularity); one closed_loop decoder serves one: split them into two sweeps")
    section = dict(spec.closed_loop or {})
    loop = spec.closed_loop_config().to_dict()
    dataset = prepare_dataset(spec, store, log)
    if dataset is None:
        raise ConfigError(f"{spec.source or spec.name}: online feedback needs a dataset (dataset: synthetic or "
                          "dir), the simulated participant's physiology and windows come from it")
    decoder = section.get("decoder")
    if decoder in ("watch", "watch_sequence"):  # issue 41: fitted on calibration sessions of the loop's participant
        decoder = _watch_decoder(store, dataset, keys[0], loop, log, SEQUENCE_LAGS if decoder == "watch_sequence" else 0)
    elif decoder:
        if not any(Path(str(decoder) + ext).is_file() for ext in (".skops", ".joblib")):
            raise ConfigError(f"{spec.source or spec.name}: closed_loop.decoder {decoder!r}: no artifact "
                              f"({decoder}.skops) there")
    else:
        task, gran = keys[0]
        decoder = str(store.root / "decoders" / f"{task}_{gran}_calibrated30pct_lda_per_participant")
        if not Path(decoder + ".skops").is_file():
            t = time.perf_counter()
            (store.root / "decoders").mkdir(parents=True, exist_ok=True)
            train_per_participant(dataset, task, gran, "calibrated", decoder, 0.3, member_decoder="lda")
            log(f"closed-loop decoder {task}/{gran} (per participant, calibrated LDA): "
                f"{time.perf_counter() - t:.1f} s -> {decoder}")
    return {**loop, "decoder": str(decoder), "dataset": str(dataset)}


WATCH_EPISODES = CALIBRATION_EPISODES  # ./nl decoders calibrate's default
SEQUENCE_LAGS = 3  # watch_sequence: benchmarks/bench_online_decoding.py's candidate (docs/results/decoders/online.csv)


def _watch_decoder(store, dataset, key: tuple[str, str], loop: dict, log, lags: int) -> str:
    """``closed_loop.decoder: watch``: the calibration-session decoder (``./nl decoders calibrate``) of the
    loop's participant, fitted once per sweep at the loop's delay (the artifact records it and the loop
    checks it), WATCH_EPISODES calibration episodes, seed 1; ``watch_sequence``: the sequence decoder of
    the same sessions (``--lags 3``)."""
    # lazy: sources.calibration loads MuJoCo and scikit-learn; importing this module does not
    from neuroloop_nodes.sources.calibration import CalibrationConfig, fit_watch_bundle

    task, gran = key
    delay = float(loop["haemodynamic_delay_s"])
    pid = str(loop["participant"]).zfill(3)
    kind = f"sequence_lag{lags}" if lags else "lda_per_participant"
    decoder = str(store.root / "decoders" / f"{task}_{gran}_watch_{pid}_delay{delay:g}_{kind}")
    if not Path(decoder + ".skops").is_file():
        t = time.perf_counter()
        (store.root / "decoders").mkdir(parents=True, exist_ok=True)
        cal = CalibrationConfig(granularity=gran, haemodynamic_delay_s=delay, episodes=WATCH_EPISODES, participants=pid, task=task,
                                lags=lags)
        fit_watch_bundle(dataset, cal).save(decoder, extra=cal.artifact_extra(dataset))
        log(f"closed-loop decoder {task}/{gran} (calibration sessions of participant {pid}, delay {delay:g} s): "
            f"{time.perf_counter() - t:.1f} s -> {decoder}")
    return decoder


def apply_noise(pairs: list, tau: float, rng) -> list:
    """The trial's decoder noise on (copies of) decoded pairs, as decode_demonstrations applies it."""

    return _apply(pairs, tau, rng)


def load_trial_demos(trial: Trial, demos: Any, decode_seed: int = 0) -> list | None:
    """demos: a demonstrations file (data.pairs_file), or the decoded pairs themselves (a Ray object). Noise applied per trial."""

    if demos is None:
        return None
    if isinstance(demos, (str, Path)):
        _, pairs = load_pairs(demos)
    else:
        pairs = demos
    tau = float(trial.config["demos"]["noise_tau"])
    rng = np.random.default_rng([int(decode_seed), int(trial.seed), 29])
    return apply_noise(pairs, tau, rng)


def _trainer(cfg, out, demos, trial: Trial, store: ResultsStore, meta: dict, participant=None):
    """The in-process Trainer, also writing the trial's rows as Parquet (with provenance) at every evaluation."""
    # lazy: loop.trainer loads torch; importing this module does not
    from neuroloop_nodes.loop.trainer import Trainer
    # lazy: loop.session loads torch; importing this module does not
    from neuroloop_nodes.loop.session import Callback

    class ParquetResults(Callback):
        def on_evaluation(self, session, row):
            store.write_trial_results(session.run_name, pd.DataFrame(session.rows), meta)

        def on_checkpoint(self, session, path):
            if session.rows:
                self.on_evaluation(session, session.rows[-1])

    # a closed-loop trial as docs/results/live/run.sh runs it: without TensorBoard, whose writer was
    # measured to change the training's floats (a 36k-step trial: 76 of 101 checkpoint tensors differ)
    tensorboard = trial.config.get("_tensorboard", trial.online_feedback == "none")
    tr = Trainer(cfg, out, demos=demos, progress=False, run_name=trial.name, tensorboard=tensorboard,
                 participant=participant)
    tr.session.callbacks.append(ParquetResults())
    return tr


def _watch_parent(trainer, period_s: float = 2.0) -> None:
    """Stop the trainer (checkpoint, return "interrupted") if this worker's parent dies.

    A runner killed with SIGKILL leaves its pool workers orphaned; without this
    they would keep training while a rerun starts the same trials again.
    """

    ppid = os.getppid()
    if ppid <= 1:
        return

    def watch():
        while True:
            time.sleep(period_s)
            if os.getppid() != ppid:
                trainer.request_stop()
                return

    threading.Thread(target=watch, daemon=True, name="watch-parent").start()


def _participant(trial: Trial, closed_loop: dict | None) -> ClosedLoopConfig:
    """Who watches the robot in a trial with online feedback (prepare_closed_loop's settings)."""
    if not closed_loop:
        raise ConfigError(f"trial {trial.name} has online feedback but the runner gave it no closed_loop "
                          "settings (experiments/trial.py prepare_closed_loop)")
    return ClosedLoopConfig.from_dict(closed_loop, where="closed_loop")


def _process_times(out: Path, wall_s: float) -> None:
    """machine.txt, cpu.txt and time.txt as docs/results/*/run.sh write them (a trial is its worker's only
    work)."""
    ru = resource.getrusage(resource.RUSAGE_SELF)
    atomic_write_text(out / "machine.txt", cpu_name() + "\n")
    atomic_write_text(out / "cpu.txt", cpu_model() + "\n")
    atomic_write_text(out / "time.txt", f"wall_s {wall_s:.2f} user_s {ru.ru_utime:.2f} sys_s {ru.ru_stime:.2f}\n")


def run_trial(trial: Trial, root: str | Path, demos: Any = None, decode_seed: int = 0, attempt: int = 1,
              keep_checkpoint: bool = False, sweep: str = "", dataset_dir: str = "",
              closed_loop: dict | None = None) -> dict:
    """Run (or resume) one trial in this process; never raises. Returns the payload for the runner.

    A trial with online feedback (``closed_loop``: prepare_closed_loop's settings) runs the closed loop
    of loop/feedback.py, decodes its own demonstrations (``demos`` is not used) and starts over
    rather than resuming (the participant's state is not saved)."""
    store = ResultsStore(root)
    t0 = time.perf_counter()
    cpu0 = time.process_time()  # this trial's CPU, not the worker's (a Ray worker runs many)
    base = {"trial": trial.name, "attempt": attempt, "host": socket.gethostname(), "pid": os.getpid(),
            "cpu": cpu_model()}
    try:
        # torch (about a second to import) only where a network runs
        import torch

        torch.set_num_threads(1)
        torch.set_flush_denormal(True)
        cfg = trial.learner_config(dataset_dir)
        out = store.trial_dir(trial.name)
        out.mkdir(parents=True, exist_ok=True)
        store.write_status(trial.name, status="running", **base, started=time.strftime("%Y-%m-%dT%H:%M:%S"))
        online = trial.online_feedback != "none"
        # a closed-loop trial decodes its own demonstrations, seeded by the trial (as the committed
        # study's runs did): their decoded labels join the online controls' pool (the running mean that
        # centres the online bonus, the draws of shuffled), so one decoding for every seed would not do
        pairs = load_trial_demos(trial, demos, decode_seed) if demos is not None and not online else None
        meta = {"sweep": sweep, "trial": trial.row(), "config": cfg.to_dict(), "provenance": provenance()}
        pairs = pairs if pairs is not None else ([] if not cfg.augmentation.injects else None)  # None: it decodes
        participant = _participant(trial, closed_loop) if online else None
        tr = _trainer(cfg, out, pairs, trial, store, meta, participant)
        resumed_from = None
        if online and tr.checkpoint_path.is_file():  # the trainer reads it only in resume()
            store.log(f"{trial.name}: a closed-loop trial does not resume (its participant is not saved); "
                      "starting over")
            tr.checkpoint_path.unlink()
        if tr.checkpoint_path.is_file():
            try:
                tr.resume()
                resumed_from = tr.learner.env_steps
            except Exception as exc:  # noqa: BLE001 - unusable checkpoint: start over, say so
                store.log(f"{trial.name}: checkpoint unusable ({exc}); starting over")
                tr = _trainer(cfg, out, pairs, trial, store, meta)
        _watch_parent(tr)
        status = tr.run()
        rows = list(tr.rows)
        if status != "done":
            store.write_status(trial.name, status="interrupted", **base, env_steps=tr.learner.env_steps)
            return {**base, "status": "interrupted", "rows": rows, "wall_s": time.perf_counter() - t0}
        if not keep_checkpoint and tr.checkpoint_path.is_file():
            tr.checkpoint_path.unlink()
        final = rows[-1]["success_rate"] if rows else None
        wall = time.perf_counter() - t0
        if tr.online is not None:
            summary = tr.feedback_summary(status)
            drive = (closed_loop or {}).get("participant_drive", "both")
            if drive != "both":  # absent at the default: the committed runs' bytes
                summary["participant_drive"] = drive
            name = Path(str((closed_loop or {}).get("decoder", ""))).name
            if "_watch_" in name:  # likewise absent otherwise
                summary["decoder_fitting"] = "watch_sequence" if "_sequence_" in name else "watch"
            atomic_write_text(out / "closed_loop.json", json.dumps(summary, indent=1, sort_keys=True))
        _process_times(out, wall)
        cpu_s = round(time.process_time() - cpu0, 2)
        store.write_status(trial.name, status="done", **base, config_hash=trial.config_hash,
                           env_steps=tr.learner.env_steps, final_success=final,
                           wall_s=round(wall, 2), train_wall_s=round(tr.wall_s, 2), cpu_s=cpu_s,
                           resumed_from=resumed_from, error=None, traceback=None)
        return {**base, "status": "done", "rows": rows, "wall_s": wall, "env_steps": tr.learner.env_steps,
                "final_success": final, "resumed_from": resumed_from, "cpu_s": cpu_s}
    except Exception as exc:  # noqa: BLE001 - reported, the runner retries
        tb = traceback.format_exc()
        try:
            store.write_status(trial.name, status="failed", **base, error=f"{type(exc).__name__}: {exc}", traceback=tb)
            atomic_write_text(store.trial_dir(trial.name) / f"error-attempt{attempt}.txt", tb)
        except OSError:
            pass
        return {**base, "status": "failed", "error": f"{type(exc).__name__}: {exc}", "traceback": tb,
                "rows": [], "wall_s": time.perf_counter() - t0}
