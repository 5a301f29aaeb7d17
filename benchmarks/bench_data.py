"""Benchmark: the default synthetic dataset (generator v3, ./nl up's) in one process and on every core.

Generates it with ``workers=1`` and ``workers=N`` one after the other in ONE launch and prints both
times, their ratio and a digest of every file (the marker without its two timings): the digests must
match each other and, with ``--reference DIR``, a dataset made earlier (e.g. by another commit).

    .venv/bin/python benchmarks/bench_data.py [--workers 2] [--reference data/synthetic_v3] [--json FILE]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "neuroloop_nodes"))
sys.path.insert(0, str(Path(__file__).resolve().parent))


def digest(root: Path) -> str:
    h = hashlib.sha256()
    for f in sorted(p for p in root.rglob("*") if p.is_file()):
        b = f.read_bytes()
        if f.name == "SYNTHETIC_DATASET.json":  # its timings differ run to run
            meta = json.loads(b)
            meta.pop("rollout_seconds", None), meta.pop("total_seconds", None)
            b = json.dumps(meta, sort_keys=True).encode()
        h.update(str(f.relative_to(root)).encode())
        h.update(b)
    return h.hexdigest()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--reference", type=Path, help="a dataset made earlier with SyntheticConfig.v3()")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    from machine import machine_info
    from neuroloop_nodes.data.synthetic import SyntheticConfig, generate_dataset

    out = {"machine": machine_info(), "runs": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for w in (1, a.workers):
            root = Path(tmp) / f"w{w}"
            t = time.perf_counter()
            meta = generate_dataset(root, SyntheticConfig.v3(), workers=w)
            out["runs"][w] = {"seconds": round(time.perf_counter() - t, 1), "rollout_seconds": meta["rollout_seconds"],
                              "digest": digest(root)}
            print(f"workers={w}: {out['runs'][w]['seconds']} s (rollouts {meta['rollout_seconds']} s), "
                  f"digest {out['runs'][w]['digest'][:16]}", flush=True)
    one, many = out["runs"][1], out["runs"][a.workers]
    out["speedup"] = round(one["seconds"] / many["seconds"], 2)
    out["same_bytes"] = one["digest"] == many["digest"]
    if a.reference:
        out["same_bytes_as_reference"] = digest(a.reference) == one["digest"]
    print(f"{a.workers} workers: {out['speedup']}x one; same bytes: {out['same_bytes']}"
          + (f"; as {a.reference}: {out['same_bytes_as_reference']}" if a.reference else ""))
    if a.json:
        a.json.write_text(json.dumps(out, indent=1) + "\n")
    return 0 if out["same_bytes"] and out.get("same_bytes_as_reference", True) else 1


if __name__ == "__main__":
    sys.exit(main())
