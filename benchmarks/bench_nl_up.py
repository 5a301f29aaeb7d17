"""The default loop (`./nl up`) under two or more parameter variants, alternated round by round so the
VM's drift falls on every variant alike: from the first online episode, the seconds to the first
evaluation at 0.9 and the cores kept busy; the env steps to 0.9 (the learning curve's part); and each
run's decoder CPU seconds, a yardstick of the machine's speed (the decoder does the same work in
every run: decoding every window of the same replay).

    .venv/bin/python benchmarks/bench_nl_up.py --variant before evaluation=service max_inflight_episodes=12 \
        --variant after --seeds 0 1 --json docs/results/bench/nl_up_pairs.json

A variant is a name and ``key=value`` overrides of neuroloop_nodes/config/loop.yaml (a key is looked up in
the section that has it: ``/**``, ``sim``, ``learner``...; ``learner.schedule.every=2`` names the section).
Needs the data and decoder `./nl up` prepares (it prepares them itself on the first run).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_info  # noqa: E402
from speed import nl_up_loop  # noqa: E402

LOOP_YAML = REPO / "neuroloop_nodes" / "config" / "loop.yaml"


def params_with(overrides: list[str], seed: int) -> dict:
    params = yaml.safe_load(LOOP_YAML.read_text())
    params["/**"]["ros__parameters"]["seed"] = seed
    for item in overrides:
        key, _, value = item.partition("=")
        if not _:
            raise SystemExit(f"error: variant override {item!r}: expected key=value")
        section, _, name = key.partition(".")
        if section in params and name:
            params[section]["ros__parameters"][name] = yaml.safe_load(value)
            continue
        holders = [s for s, body in params.items() if key in body.get("ros__parameters", {})]
        if len(holders) != 1:
            raise SystemExit(f"error: variant override {key!r}: in {holders or 'no section'} of {LOOP_YAML.name}; "
                             "name the section (sim.max_inflight_episodes=12)")
        params[holders[0]]["ros__parameters"][key] = yaml.safe_load(value)
    return params


def matmul_gflops(seconds: float = 1.0) -> float:
    """One thread's 256x256 float32 matmul rate just before a run (the machine's speed now)."""
    import torch

    torch.set_num_threads(1)
    a, b = torch.randn(256, 256), torch.randn(256, 256)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        a @ b
        n += 1
    return 2 * 256 ** 3 * n / (time.perf_counter() - t0) / 1e9


def one_run(name: str, overrides: list[str], seed: int) -> dict:
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False, dir=REPO / "runs") as fh:
        yaml.safe_dump(params_with(overrides, seed), fh, sort_keys=False)
    gflops = matmul_gflops()
    t0 = time.monotonic()
    try:
        proc = subprocess.run(["./nl", "up"], cwd=REPO, env={**os.environ, "NEUROLOOP_PARAMS": fh.name},
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    finally:  # a Ctrl-C leaves no parameters file behind in runs/
        os.unlink(fh.name)
    wall = time.monotonic() - t0
    m = re.search(r"^nl: run (runs/loop_\S+)", proc.stdout, re.M)
    if proc.returncode != 0 or not m:
        tail = "\n".join(proc.stdout.splitlines()[-15:])
        raise SystemExit(f"error: ./nl up ({name}, seed {seed}) exited with {proc.returncode}:\n{tail}")
    run = REPO / m.group(1)
    cpu = json.loads((run / "logs" / "cpu.json").read_text())
    with (run / "eval.csv").open() as fh:
        steps = next((int(r["env_steps"]) for r in csv.DictReader(fh) if float(r["success_rate"]) >= 0.9), None)
    return {"variant": name, "seed": seed, "run": str(run.relative_to(REPO)), "nl_up_s": round(wall, 1),
            "matmul_gflops_before": round(gflops, 1), **nl_up_loop(run), "env_steps_to_0.9": steps,
            "decoder_cpu_s": cpu["cpu_s"].get("decoder"), "cpu_s": cpu["online"]["cpu_s"] if "online" in cpu else None}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", nargs="+", action="append", required=True, metavar=("NAME", "KEY=VALUE"),
                    help="a name and overrides of loop.yaml; give two or more")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--json", help="write the rows and the machine here")
    a = ap.parse_args(argv)
    if len(a.variant) < 2:
        ap.error("give at least two --variant")
    (REPO / "runs").mkdir(exist_ok=True)
    out = {"machine": machine_info(), "command": " ".join(["benchmarks/bench_nl_up.py", *(argv or sys.argv[1:])]),
           "rows": []}
    for k, seed in enumerate(a.seeds):  # alternate the order each seed: neither variant always runs first
        order = a.variant if k % 2 == 0 else list(reversed(a.variant))
        for name, *overrides in order:
            row = one_run(name, overrides, seed)
            out["rows"].append(row)
            print(json.dumps(row), flush=True)
            if a.json:
                Path(a.json).write_text(json.dumps(out, indent=1) + "\n")
    print("| variant | seed | online s to 0.9 | cores busy | env steps to 0.9 | decoder CPU-s | matmul GFLOP/s |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for r in out["rows"]:
        print(f"| {r['variant']} | {r['seed']} | {r['loop_online_to_0.9_s']} | {r['loop_cores_busy']} | "
              f"{r['env_steps_to_0.9']} | {r['decoder_cpu_s']} | {r['matmul_gflops_before']} |")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:  # ./nl up stops its graph on the same Ctrl-C; the rows so far are in --json
        print("bench_nl_up: interrupted; the rows measured so far are in the --json file", file=sys.stderr)
        sys.exit(130)
