"""A sweep preset on a two-node Ray cluster of separate processes on loopback, and (unless --ray-only)
the same preset run locally first, for the ratio.

    .venv/bin/python benchmarks/bench_sweep_ray.py [--preset small] [--set total_steps=5000 ...]
        [--only SUBSTRING ...] [--costs CSV] [--workers 2] [--ray-only] [--keep DIR] [--json OUT]

Local: ``./nl sweep run --preset P --workers N``. Cluster: a head and N-1 worker nodes started
with ``ray start`` on 127.0.0.1 (neuroloop_nodes.experiments.raycluster, one CPU each), then
``./nl sweep run --preset P --ray 127.0.0.1:PORT``. Prints and records both wall times, the
cluster's start time, how many trials each node finished, and one row per trial: the node, the
CPU model its worker read, its CPU and wall seconds. Nothing else heavy should run meanwhile: the
two runs are sequential, so load that comes and goes skews the ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "neuroloop_nodes"))

from machine import describe, machine_info, write_json  # noqa: E402


def _sweep(args: list[str], env: dict, log: Path) -> tuple[dict, float]:
    t0 = time.perf_counter()
    with log.open("w") as fh:  # the runner's progress, kept beside the results
        p = subprocess.run([sys.executable, "-m", "neuroloop_nodes.experiments.sweep_cli", "run", *args, "--no-report"],
                           env=env, cwd=REPO, stdout=subprocess.PIPE, stderr=fh, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"sweep failed ({p.returncode}); its log: {log}\n{log.read_text()[-3000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1]), wall


def _trial_rows(root: Path) -> list[dict]:
    """One row per finished trial: where it ran and what it cost (the runner's status.json)."""
    rows = []
    for st in sorted(root.glob("trials/*/status.json")):
        s = json.loads(st.read_text())
        if s.get("status") == "done":
            rows.append({k: s.get(k) for k in ("trial", "ray_node", "host", "cpu", "cpu_s", "wall_s", "env_steps",
                                                "final_success")})
    return rows


def main() -> int:
    from neuroloop_nodes.experiments.raycluster import LocalCluster

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="small")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="passed to the sweep (default: total_steps=5000, eval.every_steps=2500)")
    ap.add_argument("--only", action="append", default=[], metavar="SUBSTRING", help="passed to the sweep")
    ap.add_argument("--costs", action="append", default=[], metavar="CSV", help="passed to the sweep (packing)")
    ap.add_argument("--workers", type=int, default=2, help="local workers = cluster nodes (1 CPU each)")
    ap.add_argument("--ray-only", action="store_true", help="skip the local run")
    ap.add_argument("--keep", metavar="DIR", help="keep the sweep directories here (default: a temp dir, removed)")
    ap.add_argument("--json", help="write the figures here too")
    a = ap.parse_args()
    sets = a.set or ["total_steps=5000", "eval.every_steps=2500"]
    env = dict(os.environ, PYTHONPATH=str(REPO / "neuroloop_nodes"), OMP_NUM_THREADS="1",
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    res = {"machine": machine_info(), "preset": a.preset, "set": sets, "only": a.only, "costs": a.costs,
           "nodes": a.workers}
    print(describe(res["machine"]), flush=True)
    common = ["--preset", a.preset] + [x for s in sets for x in ("--set", s)] + \
        [f"--only={o}" for o in a.only] + [x for c in a.costs for x in ("--costs", c)]
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(a.keep) if a.keep else Path(tmp)
        base.mkdir(parents=True, exist_ok=True)
        if not a.ray_only:
            res["local"], res["local_wall_s"] = _sweep(
                common + ["--out", f"{base}/local", "--workers", str(a.workers)], env, base / "local.log")
            print(f"local, {a.workers} workers: {res['local_wall_s']:.0f} s", flush=True)
        t0 = time.perf_counter()
        with LocalCluster(n_workers=a.workers - 1, cpus_per_node=1) as cluster:
            res["ray_cluster_start_s"] = round(time.perf_counter() - t0, 1)
            res["ray"], res["ray_wall_s"] = _sweep(common + ["--out", f"{base}/ray", "--ray", cluster.address], env,
                                                   base / "ray.log")
        res["ray_trials"] = _trial_rows(Path(res["ray"]["root"]))
    nodes = res["ray"].get("trials_per_node", {})
    cpus = sorted({r["cpu"] for r in res["ray_trials"] if r.get("cpu")})
    busy = sum(r["cpu_s"] or 0 for r in res["ray_trials"]) / (res["ray_wall_s"] * a.workers)
    res["ray_cpu_s_total"] = round(sum(r["cpu_s"] or 0 for r in res["ray_trials"]), 1)
    res["ray_nodes_busy"] = round(busy, 3)
    for r in res["ray_trials"]:
        print(f"  {r['trial'][:70]:70s} node {str(r['ray_node'])[:8]} {r['cpu_s']:>7} CPU-s {r['wall_s']:>7.1f} s "
              f"on {r['cpu']}", flush=True)
    print(f"Ray, {a.workers} nodes: {res['ray_wall_s']:.0f} s (+{res['ray_cluster_start_s']:.0f} s to start the "
          f"cluster); trials per node {sorted(nodes.values(), reverse=True)}; trial CPU {res['ray_cpu_s_total']:.0f} s, "
          f"{busy:.0%} of the nodes' time; CPU models {cpus}"
          + (f"; ratio local/Ray {res['local_wall_s'] / res['ray_wall_s']:.2f}" if "local_wall_s" in res else ""),
          flush=True)
    write_json(a.json, res)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
