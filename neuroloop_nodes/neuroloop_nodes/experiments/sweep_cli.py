"""Command line for sweeps: ``python -m neuroloop_nodes.experiments.sweep_cli`` (console script ``neuroloop-sweep``).

  run      run a sweep (resumable), then write its report
           --preset NAME | --sweep FILE   [--out runs/sweeps] [--workers N] [--ray ADDRESS]
           [--retries 1] [--set key=value (base config)] [--report-dir DIR] [--keep-checkpoints]
  expand   list a sweep's trials (names, studies) and counts
  report   regenerate the report of a sweep directory
  cost     projected cost of a sweep, locally and on a cluster (--measure times this machine)
  status   progress of a sweep directory
  presets  list the presets in neuroloop_nodes/config/sweeps/

Examples::

    python -m neuroloop_nodes.experiments.sweep_cli run --preset small --report-dir docs/results/small
    python -m neuroloop_nodes.experiments.sweep_cli run --preset paper --ray auto       # on a Ray cluster
    python -m neuroloop_nodes.experiments.sweep_cli cost --preset paper --measure

Exit codes: 0 every trial finished, 1 some failed (reported), 2 bad input,
3 another runner holds the sweep directory, 130 interrupted (rerun resumes).
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
from pathlib import Path

import yaml

from neuroloop_nodes.configbase import ConfigError
from neuroloop_nodes.experiments.costs import CostModel, pack, projected_s
from neuroloop_nodes.experiments.sweep import SweepSpec, load_sweep
from neuroloop_nodes.sim.fetch import make_env

__all__ = ["main", "preset_dir", "resolve_sweep", "measure_costs", "project_cost"]


def preset_dir() -> Path:
    """neuroloop_nodes/config/sweeps in the source tree, else the installed share directory."""
    src = Path(__file__).resolve().parents[2] / "config" / "sweeps"
    if src.is_dir():
        return src
    try:  # installed by colcon
        # the ament index only inside a built ROS workspace
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("neuroloop_nodes")) / "config" / "sweeps"
    except Exception:  # noqa: BLE001
        return src


def resolve_sweep(preset: str | None, sweep: str | None, sets: list[str] | None = None) -> SweepSpec:
    if bool(preset) == bool(sweep):
        raise ConfigError("give exactly one of --preset NAME or --sweep FILE")
    path = Path(sweep) if sweep else preset_dir() / f"{preset}.yaml"
    if preset and not path.is_file():
        have = sorted(p.stem for p in preset_dir().glob("*.yaml"))
        raise ConfigError(f"no preset {preset!r}; presets: {have}")
    spec = load_sweep(path)
    if sets:
        d = spec.to_dict()
        for item in sets:
            if "=" not in item:
                raise ConfigError(f"--set expects key=value, got {item!r}")
            k, v = item.split("=", 1)
            node = d["base"]
            parts = k.strip().split(".")
            for p in parts[:-1]:
                node = node.setdefault(p, {})
            node[parts[-1]] = yaml.safe_load(v)
        spec = SweepSpec.from_dict(d, source=f"{path} (+ --set)")
    return spec


# ----------------------------------------------------------------------------- cost
def measure_costs(cfg, episodes: int = 6, updates: int = 20) -> dict:
    """Time this machine: seconds per exploratory env step and per gradient step for ``cfg``'s networks."""
    # torch (about a second to import) only where a network runs
    import torch

    # lazy: agent.learner loads torch; importing this module does not
    from neuroloop_nodes.agent.learner import EnvSpec, Learner

    torch.set_num_threads(1)
    env = make_env(cfg.env_id, cfg.max_episode_steps)
    learner = Learner(cfg.replace(replay=cfg.replay.__class__(**{**cfg.replay.to_dict(), "capacity": 20_000})),
                      EnvSpec.from_env(env))
    t = time.perf_counter()
    n = 0
    for i in range(episodes):
        ep = env.rollout(learner.policy(explore=True), seed=i if i == 0 else None, episode_id=i)
        learner.add_episode(ep)
        n += ep.n_steps
    env_s = (time.perf_counter() - t) / n
    learner.update(2)  # warm-up
    t = time.perf_counter()
    learner.update(updates)
    upd_s = (time.perf_counter() - t) / updates
    env.close()
    return {"env_step_s": env_s, "update_s": upd_s}


def project_cost(spec: SweepSpec, env_step_s: float, update_s: float, workers: int, cluster_cpus=(64, 256),
                 model: CostModel | None = None) -> dict:
    """Single-thread seconds per trial (``model``'s measured and predicted costs, else projected from the
    two rates), and the wall time of the queue packed longest first, locally and on clusters."""
    trials = spec.trials()
    per_trial = [model.predict(t).cpu_s for t in trials] if model else \
        [projected_s(t, env_step_s, update_s) for t in trials]
    order = sorted(per_trial, reverse=True)
    total = sum(per_trial)
    out = {"trials": len(per_trial), "trial_s_median": sorted(per_trial)[len(per_trial) // 2] if per_trial else 0,
           "cpu_hours": total / 3600, "local_workers": workers,
           "local_wall_hours": pack(order, max(workers, 1)).wall_s / 3600}
    for n in cluster_cpus:
        out[f"cluster_{n}cpu_wall_hours"] = pack(order, n).wall_s / 3600
    if model:
        out["cost_sources"] = model.sources(trials)
    return out


def _fmt_hours(h: float) -> str:
    return f"{h * 60:.0f} min" if h < 1 else (f"{h:.1f} h" if h < 48 else f"{h / 24:.1f} days")


# ----------------------------------------------------------------------------- commands
def _load_fn(spec: str):
    mod, _, name = spec.partition(":")
    return getattr(importlib.import_module(mod), name)


def _run(args) -> int:
    # lazy: experiments.report loads pandas; importing this module does not
    from neuroloop_nodes.experiments.report import build_report, headline
    # lazy: experiments.runner loads pandas; importing this module does not
    from neuroloop_nodes.experiments.runner import RunnerBusy, run_sweep
    # lazy: experiments.trial loads pandas; importing this module does not
    from neuroloop_nodes.experiments.trial import run_trial

    spec = resolve_sweep(args.preset, args.sweep, args.set)
    s = spec.summary()
    print(f"sweep {spec.name}: {s['trials']} trials ({s['per_study']}), {s['env_steps_total']:,} env steps", file=sys.stderr)
    fn = _load_fn(args.trial_fn) if args.trial_fn else run_trial
    try:
        outcome = run_sweep(spec, args.out, workers=args.workers, ray_address=args.ray, retries=args.retries,
                            trial_fn=fn, keep_checkpoints=args.keep_checkpoints, only=args.only or None,
                            log=lambda m: print(m, file=sys.stderr, flush=True), cost_tables=args.costs)
    except RunnerBusy as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print("interrupted; rerun the same command to resume", file=sys.stderr)
        return 130
    root = Path(args.out) / spec.name
    if not args.no_report and fn is run_trial:
        md = build_report(root, args.report_dir, cost_note=_note(args.cost_note))
        print(f"report: {md}", file=sys.stderr)
        for line in headline(root):
            print("  " + line, file=sys.stderr)
    print(json.dumps(outcome.as_dict()))
    if outcome.interrupted:
        return 130
    return 0 if outcome.complete else 1


def _note(path: str | None) -> str:
    return Path(path).read_text() if path else ""


def _expand(args) -> int:
    spec = resolve_sweep(args.preset, args.sweep, args.set)
    trials = spec.trials()
    if args.names:
        for t in trials:
            print(f"{t.name}\t{','.join(t.studies)}")
    print(json.dumps(spec.summary(), indent=2))
    return 0


def _check_sweep_dir(root: str, needs: str) -> None:
    """A sweep directory (what `run` writes) or a ConfigError naming what is missing."""
    if not Path(root).is_dir():
        raise ConfigError(f"no sweep directory at {root} (`run` writes <out>/<sweep name>, e.g. runs/sweeps/small)")
    if not (Path(root) / needs).is_file():
        raise ConfigError(f"{root}: not a sweep directory: no {needs} (`run` writes it when the sweep starts)")


def _report(args) -> int:
    # lazy: experiments.report loads pandas; importing this module does not
    from neuroloop_nodes.experiments.report import build_report

    _check_sweep_dir(args.root, "sweep.yaml")
    md = build_report(args.root, args.out, cost_note=_note(args.cost_note))
    print(md)
    return 0


def _cost(args) -> int:
    # lazy: experiments.runner loads pandas; importing this module does not
    from neuroloop_nodes.experiments.runner import default_workers

    spec = resolve_sweep(args.preset, args.sweep, args.set)
    if args.measure:
        m = measure_costs(spec.base_config())
        env_s, upd_s = m["env_step_s"], m["update_s"]
        src = "measured here now"
    else:
        env_s, upd_s = args.env_step_ms / 1000, args.update_ms / 1000
        src = "given"
    workers = args.workers or default_workers()
    model = CostModel.for_sweep(spec.trials(), None, args.costs) if args.costs else None
    if model:
        src = f"measured CPU seconds from {', '.join(args.costs)} (see cost_sources), projected where none"
    p = project_cost(spec, env_s, upd_s, workers, tuple(args.cluster_cpus), model)
    print(json.dumps({"sweep": spec.name, "env_step_ms": round(env_s * 1000, 3), "update_ms": round(upd_s * 1000, 2),
                      "source": src, **{k: (round(v, 2) if isinstance(v, float) else v) for k, v in p.items()}}, indent=2))
    print(f"{spec.name}: {p['trials']} trials, ~{_fmt_hours(p['trial_s_median'] / 3600)} per trial single-threaded, "
          f"{p['cpu_hours']:,.1f} CPU-hours; here ({workers} workers): {_fmt_hours(p['local_wall_hours'])}; "
          + "; ".join(f"{n}-CPU Ray cluster: {_fmt_hours(p[f'cluster_{n}cpu_wall_hours'])}" for n in args.cluster_cpus),
          file=sys.stderr)
    return 0


def _status(args) -> int:
    # lazy: experiments.store loads pandas; importing this module does not
    from neuroloop_nodes.experiments.store import ResultsStore

    _check_sweep_dir(args.root, "trials.csv")
    store = ResultsStore(args.root)
    man = store.manifest()
    counts: dict[str, int] = {}
    for n in man["trial"]:
        st = "done" if store.is_done(n) else (store.status(n).get("status") or "pending")
        counts[st] = counts.get(st, 0) + 1
        if args.names and st != "done":
            print(f"{st:12s} {n}  {store.status(n).get('error') or ''}")
    print(json.dumps({"root": str(args.root), "trials": len(man), **counts}))
    return 0


def _presets(args) -> int:
    for p in sorted(preset_dir().glob("*.yaml")):
        spec = load_sweep(p)
        s = spec.summary()
        print(f"{p.stem:12s} {s['trials']:5d} trials  {s['total_steps_per_trial']:>10,} steps/trial  "
              f"{spec.description.strip().splitlines()[0] if spec.description else ''}")
    return 0


def _sweep_args(p) -> None:
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--preset", help="a preset name (see `presets`)")
    g.add_argument("--sweep", help="a sweep YAML file")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a base LearnerConfig key for every trial (dotted); repeatable")


def _costs_arg(p) -> None:
    p.add_argument("--costs", action="append", default=[], metavar="CSV",
                   help="measured CPU seconds per trial (a 'run' or 'trial' column and 'process_cpu_s' or 'cpu_s', "
                        "e.g. docs/results/signal/matched/time.csv): trials run longest first; repeatable")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="neuroloop-sweep", description=__doc__.split("\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__.split("\n\n", 1)[1])
    sub = parser.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("run", help="run a sweep (resumable) and write its report")
    _sweep_args(p)
    p.add_argument("--out", default="runs/sweeps", help="parent of the sweep directory (default runs/sweeps)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: 2 or the CPU count; 0 = inline)")
    p.add_argument("--ray", metavar="ADDRESS", help="run on Ray: 'auto', 'ray://host:10001', or 'local' (start one here)")
    p.add_argument("--retries", type=int, default=1, help="extra attempts for a failed trial (default 1)")
    p.add_argument("--only", action="append", default=[], metavar="SUBSTRING", help="run only trials whose name contains this")
    p.add_argument("--keep-checkpoints", action="store_true", help="keep checkpoint.pt of finished trials")
    p.add_argument("--report-dir", help="where to write the report (default: <sweep dir>/report)")
    p.add_argument("--no-report", action="store_true")
    p.add_argument("--cost-note", metavar="FILE", help="Markdown to include in the report's set-up section")
    _costs_arg(p)
    p.add_argument("--trial-fn", help=argparse.SUPPRESS)  # module:function, for tests of the runner mechanics
    p.set_defaults(func=_run)
    p = sub.add_parser("expand", help="list the trials of a sweep")
    _sweep_args(p)
    p.add_argument("--names", action="store_true", help="print every trial name")
    p.set_defaults(func=_expand)
    p = sub.add_parser("report", help="regenerate a sweep directory's report")
    p.add_argument("root", help="the sweep directory (e.g. runs/sweeps/small)")
    p.add_argument("--out", help="report directory (default <root>/report)")
    p.add_argument("--cost-note", metavar="FILE", help="Markdown to include in the report's set-up section")
    p.set_defaults(func=_report)
    p = sub.add_parser("cost", help="projected cost of a sweep")
    _sweep_args(p)
    p.add_argument("--measure", action="store_true", help="time env steps and updates on this machine (a few seconds)")
    p.add_argument("--env-step-ms", type=float, default=1.6, help="ms per env step incl. acting (without --measure)")
    p.add_argument("--update-ms", type=float, default=12.0, help="ms per gradient step (without --measure)")
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--cluster-cpus", type=int, nargs="+", default=[64, 256])
    _costs_arg(p)
    p.set_defaults(func=_cost)
    p = sub.add_parser("status", help="progress of a sweep directory (done / running / failed / pending)")
    p.add_argument("root")
    p.add_argument("--names", action="store_true", help="list the unfinished trials")
    p.set_defaults(func=_status)
    p = sub.add_parser("presets", help="list presets")
    p.set_defaults(func=_presets)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, FileNotFoundError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
