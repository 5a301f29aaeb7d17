"""A sweep's projected hours on N cores from measured trial costs, its queue packed longest first
against the sweep's own order.

    .venv/bin/python benchmarks/bench_packing.py --preset signal_matched \\
        --costs docs/results/signal/matched/time.csv [--cores 2 16 64] [--draws 500] [--json OUT]

The runner's predictions order the queue (experiments/costs.py: measured seeds of a trial's arm, else
of its update rate). What a queued trial will really cost is not known: each draw gives every trial
the CPU seconds of a random measured seed of its arm (of its rate where its arm has none), keeps the
order each policy chose, and packs it (each core takes the next trial when it frees up). Printed per
core count: the mean and 5-95 % range over draws for both orders, and the bound no order beats
(max of total / cores and the longest trial). CPU seconds are the cost tables' CPU's: name it.
"""

from __future__ import annotations

import argparse
import random
import sys
from pathlib import Path
from statistics import mean

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "neuroloop_nodes"))

from machine import describe, machine_info, write_json  # noqa: E402


def main() -> int:
    from neuroloop_nodes.experiments.costs import CostModel, pack
    from neuroloop_nodes.experiments.sweep_cli import resolve_sweep

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--preset")
    g.add_argument("--sweep")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--costs", action="append", required=True, metavar="CSV", help="measured CPU seconds per trial")
    ap.add_argument("--cpu", default="", help="the CPU model the cost tables were measured on (recorded)")
    ap.add_argument("--cores", type=int, nargs="+", default=[2, 16, 64])
    ap.add_argument("--draws", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json")
    a = ap.parse_args()
    spec = resolve_sweep(a.preset, a.sweep, a.set)
    trials = spec.trials()
    model = CostModel.for_sweep(trials, None, a.costs)
    # the pools a trial's real cost is drawn from: its arm's measured seeds, else its rate's
    pools = {t.name: model.peers(t)[0] for t in trials}
    missing = [n for n, p in pools.items() if not p]
    if missing:
        raise SystemExit(f"no measured arm or rate for {len(missing)} trials (e.g. {missing[0]}): add a cost table")
    packed_order = [t.name for t in model.order(trials)]
    spec_order = [t.name for t in trials]
    rng = random.Random(a.seed)
    res = {"machine": machine_info(), "sweep": spec.name, "set": a.set, "costs": a.costs, "cost_cpu": a.cpu,
           "trials": len(trials), "sources": model.sources(trials), "draws": a.draws, "cores": {}}
    print(describe(res["machine"]) + f"; costs measured on: {a.cpu or 'not given'}", flush=True)
    draws = [{n: rng.choice(pools[n]) for n in spec_order} for _ in range(a.draws)]
    cpu_h = mean(sum(d.values()) for d in draws) / 3600
    res["cpu_hours"] = round(cpu_h, 2)
    print(f"{spec.name}: {len(trials)} trials, {cpu_h:.1f} CPU-hours on average over {a.draws} draws "
          f"(costs: {res['sources']})", flush=True)

    def q(xs, p):
        xs = sorted(xs)
        return xs[min(len(xs) - 1, int(p * len(xs)))]

    for n in a.cores:
        walls = {k: [pack([d[x] for x in order], n).wall_s / 3600 for d in draws]
                 for k, order in (("packed", packed_order), ("sweep_order", spec_order))}
        bound = [max(sum(d.values()) / n, max(d.values())) / 3600 for d in draws]
        row = {k: {"mean_h": round(mean(v), 3), "p5_h": round(q(v, 0.05), 3), "p95_h": round(q(v, 0.95), 3)}
               for k, v in walls.items()}
        row["bound_mean_h"] = round(mean(bound), 3)
        res["cores"][str(n)] = row
        print(f"  {n:3d} cores: packed {row['packed']['mean_h']:.2f} h ({row['packed']['p5_h']:.2f}-"
              f"{row['packed']['p95_h']:.2f}), in the sweep's order {row['sweep_order']['mean_h']:.2f} h "
              f"({row['sweep_order']['p5_h']:.2f}-{row['sweep_order']['p95_h']:.2f}), bound {row['bound_mean_h']:.2f} h",
              flush=True)
    write_json(a.json, res)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
