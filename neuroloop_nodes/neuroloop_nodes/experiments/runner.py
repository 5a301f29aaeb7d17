"""Run a sweep: parallel local processes by default, a Ray cluster when given its address.

    outcome = run_sweep(spec, out_root, workers=2)                 # local processes
    outcome = run_sweep(spec, out_root, ray_address="auto")        # an existing Ray cluster
    outcome = run_sweep(spec, out_root, ray_address="local")       # Ray, started on this machine

Resumable: a trial whose ``status.json`` says done (and whose parquet reads)
is skipped; one that a killed runner left ``running`` is run again and
continues from its last checkpoint. A trial that fails (an exception, or its
worker process dying) is retried up to ``retries`` more times and reported
in the outcome, ``runner.log`` and its ``status.json`` (with the
traceback). One runner per sweep directory at a time (an exclusive lock).

Local: ``concurrent.futures.ProcessPoolExecutor`` (spawn, one fresh process
per trial, torch with one thread each); ``workers=0`` runs trials inline in
this process (debugging). If a worker process dies hard, the pool breaks and
every trial in flight at that moment is counted as a failed attempt (the
pool cannot tell which one died) and resubmitted on a new pool. A worker
whose runner dies (even by SIGKILL) notices within seconds, checkpoints its
trial and exits, so a rerun never races an orphaned worker.

Ray: ``ray.init(address=...)``, one ``@ray.remote(num_cpus=1)`` task per
trial; Ray schedules them over the cluster. A worker that dies, or a node
that is lost, fails its task (Ray's own ``max_retries`` is 0) and the trial
is retried here like a local one, so the outcome counts it; the outcome also
says which node finished each trial. Decoded demonstrations go through the object
store. Workers write checkpoints under the sweep directory, so resuming a
half-finished trial needs a filesystem shared by the nodes; without one a
rerun restarts unfinished trials from scratch (finished ones are still
skipped: the driver stores every result it receives).
"""

from __future__ import annotations

import fcntl
import json
import multiprocessing as mp
import os
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import pandas as pd
import yaml

import neuroloop_nodes
from neuroloop_nodes.data.pairs_file import load_pairs
from neuroloop_nodes.experiments.costs import CostModel, pack
from neuroloop_nodes.experiments.store import ResultsStore, atomic_write_text, provenance
from neuroloop_nodes.experiments.sweep import SweepSpec, Trial
from neuroloop_nodes.experiments.trial import demos_key, prepare_closed_loop, prepare_demos, run_trial

__all__ = ["run_sweep", "SweepOutcome", "RunnerBusy", "default_workers"]


class RunnerBusy(RuntimeError):
    """Another runner holds this sweep directory."""


def default_workers() -> int:
    """One worker per CPU (2 on the developer machines); each trial uses one torch thread."""
    return max(1, os.cpu_count() or 1)


@dataclass
class SweepOutcome:
    root: Path
    total: int
    skipped: list[str] = field(default_factory=list)
    done: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)  # name -> last error
    retried: dict[str, int] = field(default_factory=dict)  # name -> attempts used
    interrupted: list[str] = field(default_factory=list)
    nodes: dict[str, str] = field(default_factory=dict)  # name -> Ray node id that finished it (Ray only)
    wall_s: float = 0.0

    @property
    def complete(self) -> bool:
        return not self.failed and not self.interrupted and len(self.done) + len(self.skipped) == self.total

    def as_dict(self) -> dict:
        return {"root": str(self.root), "total": self.total, "skipped": len(self.skipped), "done": len(self.done),
                "failed": self.failed, "retried": self.retried, "interrupted": self.interrupted,
                "complete": self.complete, "wall_s": round(self.wall_s, 1),
                **({"trials_per_node": _count(self.nodes.values())} if self.nodes else {})}


def _count(values) -> dict[str, int]:
    out: dict[str, int] = {}
    for v in values:
        out[v] = out.get(v, 0) + 1
    return out


def _init_worker() -> None:
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["MKL_NUM_THREADS"] = "1"
    os.environ.setdefault("MUJOCO_GL", "egl")


def _write_sweep_files(spec: SweepSpec, store: ResultsStore, trials: list[Trial]) -> None:
    store.root.mkdir(parents=True, exist_ok=True)
    atomic_write_text(store.root / "sweep.yaml", yaml.safe_dump(spec.to_dict(), sort_keys=False))
    man = pd.DataFrame([t.row() for t in trials])
    tmp = store.root / ".trials.csv.tmp"
    man.to_csv(tmp, index=False)
    os.replace(tmp, store.root / "trials.csv")
    prov = provenance()
    prov["started"] = time.strftime("%Y-%m-%dT%H:%M:%S")
    prov["sweep_fingerprint"] = spec.fingerprint()
    atomic_write_text(store.root / "provenance.json", json.dumps(prov, indent=2))


def run_sweep(spec: SweepSpec, out_root: str | Path, workers: int | None = None, ray_address: str | None = None,
              retries: int = 1, trial_fn: Callable = run_trial, keep_checkpoints: bool = False,
              only: list[str] | None = None, log: Callable[[str], None] | None = None,
              cost_tables: list[str | Path] | None = None) -> SweepOutcome:
    """Run every unfinished trial of ``spec`` under ``out_root/spec.name``, longest predicted first
    (experiments/costs.py: its finished trials' CPU seconds and ``cost_tables``)."""
    root = Path(out_root) / spec.name
    store = ResultsStore(root)
    root.mkdir(parents=True, exist_ok=True)
    lock = open(root / ".runner.lock", "w")
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        lock.close()
        raise RunnerBusy(f"another runner is using {root} (lock {root / '.runner.lock'})") from None

    def say(msg: str) -> None:
        store.log(msg)
        if log:
            log(msg)

    t0 = time.perf_counter()
    try:
        trials = spec.trials()
        if only:
            trials = [t for t in trials if any(o in t.name for o in only)]
        _write_sweep_files(spec, store, spec.trials())
        outcome = SweepOutcome(root, len(trials))
        pending = []
        for t in trials:
            if store.is_done(t.name):
                h = store.status(t.name).get("config_hash")
                if h is None or h == t.config_hash:
                    outcome.skipped.append(t.name)
                    continue
                say(f"{t.name}: finished with another configuration (the sweep changed); running it again")
                store.write_status(t.name, status="stale")
            pending.append(t)
        model = CostModel.for_sweep(spec.trials(), store, cost_tables or ())
        say(f"runner start: {len(trials)} trials, {len(outcome.skipped)} finished (skipped), {len(pending)} to run; "
            f"{'ray ' + ray_address if ray_address else f'{default_workers() if workers is None else workers} local workers'}")
        if pending:
            # closed-loop trials decode their own (experiments/trial.py run_trial)
            shared = [t for t in pending if t.online_feedback == "none"]
            demo_paths = prepare_demos(spec, store, shared, log=say) if trial_fn is run_trial else {}
            dataset_dir = str(store.dataset_dir) if "synthetic" in spec.dataset else str(spec.dataset.get("dir", ""))
            kwargs = dict(decode_seed=spec.decode_seed, keep_checkpoint=keep_checkpoints, sweep=spec.name,
                          dataset_dir=dataset_dir)
            closed_loop = prepare_closed_loop(spec, store, pending, log=say) if trial_fn is run_trial else None
            if closed_loop is not None:  # trials with online feedback: the participant and its decoder
                kwargs["closed_loop"] = closed_loop
            if ray_address:
                _run_ray(pending, store, demo_paths, kwargs, ray_address, retries, trial_fn, outcome, say, model)
            else:
                n = default_workers() if workers is None else workers
                _say_packing(model, pending, max(n, 1), say)
                _run_local(model.order(pending), store, demo_paths, kwargs, n, retries, trial_fn, outcome, say, model)
        outcome.wall_s = time.perf_counter() - t0
        say(f"runner end: {json.dumps(outcome.as_dict())}")
        return outcome
    finally:
        fcntl.flock(lock, fcntl.LOCK_UN)
        lock.close()


def _say_packing(model: CostModel, pending: list[Trial], workers: int, say) -> None:
    """The queue's predicted wall time, packed longest first, beside the sweep file's own order."""
    packed = pack([model.predict(t).cpu_s for t in model.order(pending)], workers)
    plain = pack([model.predict(t).cpu_s for t in pending], workers)
    src = ", ".join(f"{v} {k}" for k, v in sorted(model.sources(pending).items()))
    say(f"queue: {len(pending)} trials longest first by predicted CPU ({src}): predicted "
        f"{packed.wall_s / 3600:.2f} h on {workers} worker(s), {packed.busy:.0%} busy "
        f"(in the sweep's order: {plain.wall_s / 3600:.2f} h); {packed.cpu_s / 3600:.2f} CPU-hours")


def _record(payload: dict, trial: Trial, store: ResultsStore, attempts: dict, retries: int,
            outcome: SweepOutcome, say, model: CostModel | None = None) -> bool:
    """Store a payload; returns True when the trial should be retried."""
    name = trial.name
    st = payload.get("status")
    if st == "done":
        # the driver stores what it received (a Ray worker may have written to another machine's disk)
        if payload.get("rows") is not None and not store.is_done(name):
            df = pd.DataFrame(payload["rows"])
            store.write_trial_results(name, df, {"trial": trial.row(), "config": trial.config,
                                                 "provenance": provenance()})
            store.write_status(name, status="done", attempt=payload.get("attempt"), wall_s=payload.get("wall_s"),
                               final_success=payload.get("final_success"), host=payload.get("host"))
        # which CPU ran it and what it cost there (the worker read its CPU; on Ray, its node)
        where = {k: payload[k] for k in ("cpu", "cpu_s", "ray_node") if payload.get(k)}
        if where:
            store.write_status(name, **where)
        if model is not None and payload.get("cpu_s"):
            model.add(name, payload["cpu_s"])
        outcome.done.append(name)
        outcome.failed.pop(name, None)
        if payload.get("ray_node"):
            outcome.nodes[name] = payload["ray_node"]
        if attempts[name] > 1:
            outcome.retried[name] = attempts[name]
        where = f", node {payload['ray_node'][:12]}" if payload.get("ray_node") else ""
        where += f", {payload['cpu_s']:.0f} CPU-s on {payload['cpu']}" if payload.get("cpu_s") else ""
        say(f"done {name} (attempt {attempts[name]}, {payload.get('wall_s', 0):.1f} s, "
            f"final success {payload.get('final_success')}, resumed from {payload.get('resumed_from')}{where})")
        return False
    if st == "interrupted":
        outcome.interrupted.append(name)
        say(f"interrupted {name} (checkpoint kept; rerun to continue)")
        return False
    err = str(payload.get("error", "unknown error"))
    short = err.strip().splitlines()[-1][:300] if err.strip() else err
    outcome.failed[name] = err
    store.write_status(name, status="failed", attempt=attempts[name], error=err,
                       traceback=payload.get("traceback"))
    if attempts[name] <= retries:
        outcome.retried[name] = attempts[name] + 1
        say(f"failed {name} (attempt {attempts[name]}): {short}; retrying")
        return True
    say(f"FAILED {name} after {attempts[name]} attempt(s): {short}")
    return False


def _run_local(pending, store, demo_paths, kwargs, workers, retries, trial_fn, outcome, say, model=None) -> None:
    attempts = {t.name: 0 for t in pending}

    def demos_for(t):
        k = demos_key(t)
        return str(demo_paths[k]) if k in demo_paths else None

    if workers <= 0:  # inline, in this process
        queue = list(pending)
        while queue:
            t = queue.pop(0)
            attempts[t.name] += 1
            p = trial_fn(t, str(store.root), demos_for(t), attempt=attempts[t.name], **kwargs)
            if _record(p, t, store, attempts, retries, outcome, say, model):
                queue.append(t)
        return
    os.environ["OMP_NUM_THREADS"] = "1"  # inherited by the spawned workers

    queue = list(pending)
    while queue:
        ex = ProcessPoolExecutor(max_workers=min(workers, len(queue)), mp_context=mp.get_context("spawn"),
                                 initializer=_init_worker, max_tasks_per_child=1)
        futs = {}
        broken = False
        try:
            def submit(t):
                attempts[t.name] += 1
                futs[ex.submit(trial_fn, t, str(store.root), demos_for(t), attempt=attempts[t.name], **kwargs)] = t

            for t in queue[:workers]:
                submit(t)
            queue = queue[workers:]
            while futs:
                finished, _ = wait(futs, return_when=FIRST_COMPLETED)
                for fu in finished:
                    t = futs.pop(fu)
                    try:
                        p = fu.result()
                    except BrokenProcessPool as exc:
                        p = {"status": "failed", "error": f"worker process died ({exc})", "attempt": attempts[t.name]}
                        broken = True
                    except Exception as exc:  # noqa: BLE001 - e.g. the payload could not be unpickled
                        p = {"status": "failed", "error": f"{type(exc).__name__}: {exc}", "attempt": attempts[t.name]}
                    if _record(p, t, store, attempts, retries, outcome, say, model):
                        queue.append(t)
                    if model is not None:  # a finished trial's CPU refines the rest's predictions
                        queue = model.order(queue)
                    if not broken and queue:
                        submit(queue.pop(0))
                if broken:
                    for fu, t in list(futs.items()):  # the pool is gone: everything in flight failed
                        futs.pop(fu)
                        p = {"status": "failed", "error": "worker pool broke while this trial ran",
                             "attempt": attempts[t.name]}
                        if _record(p, t, store, attempts, retries, outcome, say, model):
                            queue.append(t)
                    break
        except KeyboardInterrupt:
            say("runner interrupted: workers checkpoint their trials; rerun to resume")
            ex.shutdown(wait=True, cancel_futures=True)
            raise
        finally:
            ex.shutdown(wait=not broken, cancel_futures=True)


def _on_ray_node(trial_fn, *args, **kwargs):
    """A trial in a Ray worker; its payload says which node ran it."""
    # Ray is optional: only the Ray runner needs it
    import ray

    p = trial_fn(*args, **kwargs)
    return dict(p, ray_node=ray.get_runtime_context().get_node_id()) if isinstance(p, dict) else p


def _run_ray(pending, store, demo_paths, kwargs, address, retries, trial_fn, outcome, say, model=None) -> None:
    try:
        # Ray is optional: only the Ray runner needs it
        import ray
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise RuntimeError("the Ray runner needs `pip install ray` (see requirements.txt)") from exc



    started_here = not ray.is_initialized()
    env_vars = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    if started_here:
        if address == "local":  # workers on this machine: same import path as the driver
            env_vars["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
            ray.init(include_dashboard=False, log_to_driver=False, runtime_env={"env_vars": env_vars})
        else:  # ship this checkout's package to the cluster (Ray's py_modules); deps must be installed there
            pkg = str(Path(next(iter(neuroloop_nodes.__path__))))
            ray.init(address=address, log_to_driver=False, runtime_env={"env_vars": env_vars, "py_modules": [pkg]})
    alive = [n for n in ray.nodes() if n.get("Alive")]
    say(f"ray: {len(alive)} node(s), {ray.cluster_resources().get('CPU', 0):.0f} CPUs in the cluster")
    try:
        refs_demo = {}
        for k, path in demo_paths.items():  # through the object store: nodes need no shared disk for data
            refs_demo[k] = ray.put(load_pairs(path)[1])
        # Ray's own retries would hide a lost worker from the outcome: this driver retries instead
        # (a crashed worker or lost node comes back as an exception, counted as a failed attempt).
        task = ray.remote(num_cpus=1, max_retries=0)(_on_ray_node)
        attempts = {t.name: 0 for t in pending}
        inflight = {}

        def submit(t):
            attempts[t.name] += 1
            ref = task.remote(trial_fn, t, str(store.root), refs_demo.get(demos_key(t)), attempt=attempts[t.name],
                              **kwargs)
            inflight[ref] = t

        # as many in flight as the cluster has CPUs, the rest queued here in order: Ray does not
        # promise to start tasks in the order they were submitted, and the order is the packing
        queue = model.order(pending) if model is not None else list(pending)

        def fill():
            room = max(1, int(ray.cluster_resources().get("CPU", 1))) - len(inflight)
            for _ in range(max(room, 0)):
                if queue:
                    submit(queue.pop(0))

        if model is not None:
            _say_packing(model, pending, max(1, int(ray.cluster_resources().get("CPU", 1))), say)
        fill()
        while inflight:
            ready, _ = ray.wait(list(inflight), num_returns=1)
            for ref in ready:
                t = inflight.pop(ref)
                try:
                    p = ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - its worker died or its node was lost
                    p = {"status": "failed", "error": f"{type(exc).__name__}: {exc}", "attempt": attempts[t.name]}
                if _record(p, t, store, attempts, retries, outcome, say, model):
                    queue.append(t)
                if model is not None:
                    queue = model.order(queue)
            fill()
    finally:
        if started_here:
            ray.shutdown()
