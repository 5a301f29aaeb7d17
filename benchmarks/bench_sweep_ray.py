"""A sweep preset run locally and on a two-node Ray cluster of separate processes, same machine, one after the other.

    .venv/bin/python benchmarks/bench_sweep_ray.py [--preset small] [--set total_steps=5000 ...]
        [--workers 2] [--json OUT]

Local: ``./nl sweep run --preset P --workers N``. Cluster: a head and N-1 worker nodes started
with ``ray start`` on 127.0.0.1 (neuroloop_nodes.experiments.raycluster, one CPU each), then
``./nl sweep run --preset P --ray 127.0.0.1:PORT``. Prints and records both wall times, the
cluster's start time and how many trials each node finished. Nothing else heavy should run
meanwhile: the two runs are sequential, so load that comes and goes skews the ratio.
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


def _sweep(args: list[str], env: dict) -> tuple[dict, float]:
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "neuroloop_nodes.experiments.sweep_cli", "run", *args, "--no-report"],
                       env=env, cwd=REPO, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"sweep failed ({p.returncode}):\n{p.stderr[-3000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1]), wall


def main() -> int:
    from neuroloop_nodes.experiments.raycluster import LocalCluster

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="small")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="passed to the sweep (default: total_steps=5000, eval.every_steps=2500)")
    ap.add_argument("--workers", type=int, default=2, help="local workers = cluster nodes (1 CPU each)")
    ap.add_argument("--json", help="write the figures here too")
    a = ap.parse_args()
    sets = a.set or ["total_steps=5000", "eval.every_steps=2500"]
    env = dict(os.environ, PYTHONPATH=str(REPO / "neuroloop_nodes"), OMP_NUM_THREADS="1",
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    res = {"machine": machine_info(), "preset": a.preset, "set": sets, "nodes": a.workers}
    print(describe(res["machine"]), flush=True)
    common = ["--preset", a.preset] + [x for s in sets for x in ("--set", s)]
    with tempfile.TemporaryDirectory() as tmp:
        res["local"], res["local_wall_s"] = _sweep(common + ["--out", f"{tmp}/local", "--workers", str(a.workers)], env)
        print(f"local, {a.workers} workers: {res['local_wall_s']:.0f} s", flush=True)
        t0 = time.perf_counter()
        with LocalCluster(n_workers=a.workers - 1, cpus_per_node=1) as cluster:
            res["ray_cluster_start_s"] = time.perf_counter() - t0
            res["ray"], res["ray_wall_s"] = _sweep(common + ["--out", f"{tmp}/ray", "--ray", cluster.address], env)
    nodes = res["ray"].get("trials_per_node", {})
    print(f"Ray, {a.workers} nodes: {res['ray_wall_s']:.0f} s (+{res['ray_cluster_start_s']:.0f} s to start the "
          f"cluster); trials per node {sorted(nodes.values(), reverse=True)}; ratio local/Ray "
          f"{res['local_wall_s'] / res['ray_wall_s']:.2f}", flush=True)
    write_json(a.json, res)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
