"""Decode latency per window and synthetic-dataset generation throughput.

    .venv/bin/python benchmarks/bench_decoders.py [--windows 2000]

Latency is for ``MLPDecoder.decode`` on one raw (21, 8) window, features
included, the call a ROS decoder node makes per message; median and p99 in
microseconds, single-threaded. Generation throughput is env steps/s and
sessions/s of a --small dataset (Fetch rollouts + fNIRS model + writing).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "neuroloop_nodes"))

import numpy as np  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--windows", type=int, default=2000)
    a = ap.parse_args()
    from neuroloop_nodes.data.loader import load_dataset
    from neuroloop_nodes.data.synthetic import SyntheticConfig, generate_dataset
    from neuroloop_nodes.decoders.evaluation import dataset_windows
    from neuroloop_nodes.decoders.registry import create

    with tempfile.TemporaryDirectory() as tmp:
        cfg = SyntheticConfig.small()
        t0 = time.perf_counter()
        meta = generate_dataset(tmp, cfg)
        dt = time.perf_counter() - t0
        n_sessions = cfg.n_passive + cfg.n_active
        print(f"generation (--small, {n_sessions} sessions): {dt:.2f} s total, "
              f"{meta['env_steps'] / dt:.0f} env steps/s end to end, "
              f"{meta['env_steps'] / meta['rollout_seconds']:.0f} env steps/s rollouts only, "
              f"{n_sessions / dt:.2f} sessions/s")
        ws = dataset_windows(load_dataset(tmp, "pooled"))
    print(f"{'granularity':<12}{'median us':>10}{'p99 us':>10}{'batch us/window':>17}")
    rng = np.random.default_rng(0)
    for g in ("binary", "ternary", "continuous"):
        dec = create("mlp", granularity=g).fit(ws.features, ws.labels[g], groups=ws.participant)
        idx = rng.integers(0, len(ws), a.windows)
        for i in idx[:50]:
            dec.decode(ws.samples[i])  # warm-up
        lat = np.empty(len(idx))
        for k, i in enumerate(idx):
            t = time.perf_counter_ns()
            dec.decode(ws.samples[i])
            lat[k] = (time.perf_counter_ns() - t) / 1e3
        t = time.perf_counter()
        dec.decode_batch(ws.samples[idx])
        batch = (time.perf_counter() - t) / len(idx) * 1e6
        print(f"{g:<12}{np.median(lat):>10.0f}{np.percentile(lat, 99):>10.0f}{batch:>17.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
