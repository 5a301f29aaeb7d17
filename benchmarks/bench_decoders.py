"""Decode latency per window, scikit-learn against the numpy fast path, and dataset-generation throughput.

    .venv/bin/python benchmarks/bench_decoders.py [--windows 2000] [--dataset DIR] [--json OUT]

Latency is the decoder node's code path for one window (raw (21, 8) samples):
``compute_features`` then ``decode_batch`` of that one feature vector, the
same as ``MLPDecoder.decode``. Each decoder (mlp, lda) x granularity is timed
twice in the same process on the same windows, interleaved: with
scikit-learn's ``predict_proba`` / ``predict`` (the fast path switched off)
and with the compiled numpy forward pass (decoders/fastpath.py, the
default). Median and p99 in microseconds, single-threaded; goal p99 < 500.
Without --dataset a --small synthetic dataset is generated (its throughput
is printed too).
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

from machine import describe, machine_info, write_json  # noqa: E402


def _time(dec, windows, forward) -> np.ndarray:
    dec._fast = (dec.model, forward)  # forward None: scikit-learn
    lat = np.empty(len(windows))
    for k, w in enumerate(windows):
        t = time.perf_counter_ns()
        dec.decode(w)
        lat[k] = (time.perf_counter_ns() - t) / 1e3
    return lat


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--windows", type=int, default=2000)
    ap.add_argument("--dataset", help="an existing dataset directory (default: generate a --small one)")
    ap.add_argument("--json", help="write the figures here too")
    a = ap.parse_args()
    from neuroloop_nodes.data.loader import load_dataset
    from neuroloop_nodes.data.synthetic import SyntheticConfig, generate_dataset
    from neuroloop_nodes.decoders.evaluation import dataset_windows
    from neuroloop_nodes.decoders.registry import create

    res: dict = {"machine": machine_info(), "windows": a.windows, "latency_us": {}}
    print(describe(res["machine"]))
    with tempfile.TemporaryDirectory() as tmp:
        if a.dataset:
            ws = dataset_windows(load_dataset(a.dataset, "pooled"))
        else:
            cfg = SyntheticConfig.small()
            t0 = time.perf_counter()
            meta = generate_dataset(tmp, cfg)
            dt = time.perf_counter() - t0
            n_sessions = cfg.n_passive + cfg.n_active
            res["generation"] = {"sessions": n_sessions, "seconds": dt, "env_steps_per_s": meta["env_steps"] / dt,
                                 "rollout_env_steps_per_s": meta["env_steps"] / meta["rollout_seconds"]}
            print(f"generation (--small, {n_sessions} sessions): {dt:.2f} s total, "
                  f"{meta['env_steps'] / dt:.0f} env steps/s end to end, "
                  f"{meta['env_steps'] / meta['rollout_seconds']:.0f} env steps/s rollouts only, "
                  f"{n_sessions / dt:.2f} sessions/s")
            ws = dataset_windows(load_dataset(tmp, "pooled"))
    print(f"{'decoder':<8}{'granularity':<12}{'sklearn p50':>12}{'p99':>8}{'fast p50':>10}{'p99':>8}"
          f"{'p99 ratio':>10}  (us per window)")
    rng = np.random.default_rng(0)
    for name in ("mlp", "lda"):
        for g in ("binary", "ternary", "continuous"):
            dec = create(name, granularity=g).fit(ws.features, ws.labels[g], groups=ws.participant)
            forward = dec.forward
            if forward is None:
                print(f"{name:<8}{g:<12} no fast path (scikit-learn only)")
            windows = ws.samples[rng.integers(0, len(ws), a.windows)]
            for w in windows[:50]:
                dec.decode(w)  # warm-up
            # interleave blocks so both see the same machine load
            sk, fa = [], []
            for block in np.array_split(windows, 10):
                sk.append(_time(dec, block, None))
                fa.append(_time(dec, block, forward))
            sk, fa = np.concatenate(sk), np.concatenate(fa)
            row = {"sklearn_p50": float(np.median(sk)), "sklearn_p99": float(np.percentile(sk, 99)),
                   "fast_p50": float(np.median(fa)), "fast_p99": float(np.percentile(fa, 99))}
            res["latency_us"][f"{name}/{g}"] = row
            print(f"{name:<8}{g:<12}{row['sklearn_p50']:>12.0f}{row['sklearn_p99']:>8.0f}{row['fast_p50']:>10.0f}"
                  f"{row['fast_p99']:>8.0f}{row['sklearn_p99'] / row['fast_p99']:>9.1f}x")
    worst = max(r["fast_p99"] for r in res["latency_us"].values())
    print(f"worst fast-path p99: {worst:.0f} us (goal < 500 us)")
    res["worst_fast_p99_us"] = worst
    write_json(a.json, res)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
