"""docs/results/bench/speed.json: the speed figures of issue "Fast in the graph", each with the command
that produced it and the CPU it ran on, from the benchmarks' own outputs.

    .venv/bin/python benchmarks/speed.py --learner LEARNER.json --loop LOOP.txt [--nl-up-run RUN_DIR] \
        [--suite-cold-s S --suite-source TEXT] [--nl-up-cold-s S --nl-up-source TEXT] [--out docs/results/bench/speed.json]

LEARNER.json: `benchmarks/bench_learner.py --threads 1 --json LEARNER.json` (update vs matmul rate, HER and
paper schedules vs SB3); LOOP.txt: the output of `benchmarks/bench_loop.py --schedule every4 --sims 1 2
--no-participant` (the tuned schedule, 0.05 gradient steps per env step: graph vs in-process, 2 sims vs 1).
RUN_DIR: a `./nl up` run directory (runs/loop_*): its launcher's logs/cpu.json gives the cores busy from the
first online episode on, its logs/learner.log the seconds from the injection's end (online learning starts)
to the log line of the first evaluation at 0.9.
Figures a run did not measure stay null, with the reason, rather than being carried over silently.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LEARNER_CMD = "OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_learner.py --threads 1 --json {path}"
LOOP_CMD = ".venv/bin/python benchmarks/bench_loop.py --schedule every4 --steps 20000 --sims 1 2 --no-participant --rounds 3"


def loop_ratios(text: str) -> dict[str, float]:
    """graph (1 sim) / in-process and 2 sims / 1 sim: the medians over rounds where bench_loop ran
    --rounds, else from its one table: online env steps over wall seconds (the table's env steps/s column
    is rounded)."""
    out = {}
    m1 = re.search(r"^  graph, 1 sim / in-process: median ([\d.]+)", text, re.M)
    m2 = re.search(r"^  2 sims / 1 sim: median ([\d.]+)", text, re.M)
    if m1:
        out["graph_vs_inprocess_tuned"] = float(m1.group(1))
    if m2:
        out["graph_two_sims_vs_one"] = float(m2.group(1))
    if out:
        return out
    rate = {}  # the gradient-steps column is newer: optional
    for m in re.finditer(r"^\| (in-process Trainer|ROS graph, (\d) sims?, same settings) \| (\d+) \|(?: -?\d+ \|)? ([\d.]+) \|",
                         text, re.M):
        rate["inprocess" if m.group(1).startswith("in-process") else f"graph{m.group(2)}"] = \
            float(m.group(3)) / float(m.group(4))
    if "inprocess" in rate and "graph1" in rate:
        out["graph_vs_inprocess_tuned"] = rate["graph1"] / rate["inprocess"]
    if "graph1" in rate and "graph2" in rate:
        out["graph_two_sims_vs_one"] = rate["graph2"] / rate["graph1"]
    return out


_LOG_LINE = re.compile(r"\[INFO\] \[(\d+\.\d+)\] \[learner\]: (.*)")


def nl_up_loop(run_dir: Path, target: float = 0.9) -> dict[str, float | None]:
    """loop_cores_busy and loop_online_to_0.9_s of one `./nl up` run directory (None where it lacks them)."""
    out: dict[str, float | None] = {"loop_cores_busy": None, "loop_online_to_0.9_s": None}
    cpu = run_dir / "logs" / "cpu.json"
    if cpu.exists():
        out["loop_cores_busy"] = json.loads(cpu.read_text()).get("online", {}).get("cores_busy")
    log = run_dir / "logs" / "learner.log"
    if log.exists():
        online_from = None
        for m in _LOG_LINE.finditer(log.read_text(errors="replace")):
            t, text = float(m.group(1)), m.group(2)
            if text.startswith("injected ") and online_from is None:
                online_from = t
            ev = re.match(r"eval at (\d+) env steps: success ([\d.]+)", text)
            if ev and online_from is not None and float(ev.group(2)) >= target:
                out["loop_online_to_0.9_s"] = round(t - online_from, 1)
                break
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--learner", help="bench_learner.py --json output (its figures null without)")
    ap.add_argument("--loop", help="bench_loop.py output (text) at the tuned schedule (its figures null without)")
    ap.add_argument("--nl-up-run", help="a ./nl up run directory (runs/loop_*): cores busy, online seconds to 0.9")
    ap.add_argument("--suite-cold-s", type=float)
    ap.add_argument("--suite-source", default="", help="how the suite time was measured")
    ap.add_argument("--nl-up-cold-s", type=float)
    ap.add_argument("--nl-up-source", default="", help="how and on which CPU the cold ./nl up was measured")
    ap.add_argument("--cpu-detail", default="",
                    help="family, model, stepping where LEARNER.json predates its cpu_family_model field")
    ap.add_argument("--out", default=str(REPO / "docs" / "results" / "bench" / "speed.json"))
    a = ap.parse_args(argv)
    for flag, path in (("--learner", a.learner), ("--loop", a.loop), ("--nl-up-run", a.nl_up_run)):
        if path and not Path(path).exists():
            ap.error(f"{flag} {path}: no such file or directory")
    if a.nl_up_run and not (Path(a.nl_up_run) / "logs" / "learner.log").is_file():
        ap.error(f"--nl-up-run {a.nl_up_run}: not a ./nl up run directory (no logs/learner.log)")
    try:
        learner = json.loads(Path(a.learner).read_text()) if a.learner else {}
    except (ValueError, OSError) as exc:
        ap.error(f"--learner {a.learner}: not a bench_learner.py --json output ({exc})")
    ratios = loop_ratios(Path(a.loop).read_text(errors="replace")) if a.loop else {}
    if not learner:  # no learner file: the machine this runs on (where the ./nl up runs ran)
        sys.path[:0] = [str(Path(__file__).resolve().parent), str(REPO / "neuroloop_nodes")]
        from machine import machine_info

        cpu = machine_info()
    else:
        cpu = learner.get("machine", {})
    her, paper = learner.get("her", {}), learner.get("paper", {})
    best = lambda d: max((v for k, v in d.items() if k.startswith("speedup_")), default=None)  # noqa: E731
    NOT = "not measured in this run"
    learner_cmd = LEARNER_CMD.format(path=a.learner) if a.learner else NOT
    loop_cmd = LOOP_CMD if a.loop else NOT
    figures = {
        "graph_vs_inprocess_tuned": (ratios.get("graph_vs_inprocess_tuned"), loop_cmd, "target >= 1.2"),
        "graph_two_sims_vs_one": (ratios.get("graph_two_sims_vs_one"), loop_cmd, "target > 1"),
        "update_matmul_fraction": (learner.get("update", {}).get("fraction_of_matmul_rate"),
                                   learner_cmd, "target >= 0.85"),
        "her_vs_sb3": (best(her), learner_cmd, "best variant; target 2"),
        "paper_vs_sb3": (best(paper), learner_cmd, "best variant"),
        "nl_up_cold_s": (a.nl_up_cold_s, a.nl_up_source or "not measured in this run", "target <= 720"),
        "suite_cold_s": (a.suite_cold_s, a.suite_source or "not measured in this run", "target <= 720"),
    }
    up = nl_up_loop(Path(a.nl_up_run)) if a.nl_up_run else {}
    up_cmd = (f"./nl up; {a.nl_up_run}/logs/cpu.json (online.cores_busy) and logs/learner.log" if a.nl_up_run
              else "not measured in this run")
    figures["loop_cores_busy"] = (up.get("loop_cores_busy"), up_cmd, "target >= 1.8 (from the first online episode)")
    figures["loop_online_to_0.9_s"] = (up.get("loop_online_to_0.9_s"), up_cmd, "target <= 240")
    out = {k: v for k, (v, _, _) in figures.items()}
    detail = cpu.get("cpu_family_model") or a.cpu_detail or cpu.get("cpu_model", "?")
    out["cpu"] = f"{detail} ({cpu.get('torch_cpu_capability', '?')}; flags {', '.join(cpu.get('cpu_flags', []))}; " \
                 f"{cpu.get('cores', '?')} cores)"
    # the graph `./nl up` chooses on this machine (neuroloop_nodes/tools/sims.py): two sims only with a core for the second
    sys.path.insert(0, str(REPO / "neuroloop_nodes"))
    from neuroloop_nodes.tools.sims import graph_for

    cores = cpu.get("cores")
    out["nl_up_graph"] = (f"{graph_for(int(cores))[1]}" if isinstance(cores, int) else "cores not recorded")
    out["commands"] = {k: c for k, (_, c, _) in figures.items()}
    out["targets"] = {k: t for k, (_, _, t) in figures.items()}
    out["variants"] = {"her": {k: v for k, v in her.items() if k.startswith("speedup_")},
                       "paper": {k: v for k, v in paper.items() if k.startswith("speedup_")}}
    Path(a.out).write_text(json.dumps(out, indent=1) + "\n")
    json.dump(out, sys.stdout, indent=1)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
