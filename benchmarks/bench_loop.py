"""Benchmark: the ROS graph vs the in-process trainer, and window-to-learner latency.

Prints, from ONE launch (so both run on the same, equally noisy machine):
- training throughput (env steps/s including gradient updates and
  evaluations) of the in-process Trainer and of the five-node graph at the
  same learner settings, and their ratio (goal: graph >= 85 %);
- latency from a window's publication by fnirs_replay to its feedback
  arriving in the learner, p50 / p99, with the replay at 100x real time, for
  the two phases apart: the recorded windows of the injection phase (goal:
  p99 < 20 ms) and, in the run with the simulated participant, the
  participant's windows about the online episodes (goal: p99 < 1 s). Window
  publish times come from the recorded bag (DDS source timestamps); receive
  times from the learner.

    scripts/setup.sh && .venv/bin/python benchmarks/bench_loop.py [--steps 20000]
"""

from __future__ import annotations

import argparse
import csv
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "neuroloop_nodes"))
sys.path.insert(0, str(REPO / "benchmarks"))

from machine import ros_env as _ros_env  # noqa: E402


def ros_env(log_dir: Path) -> dict[str, str]:
    return _ros_env(log_dir, 60, 30)


def make_assets(work: Path) -> tuple[Path, Path]:
    from neuroloop_nodes.data.synthetic import SyntheticConfig, generate_dataset
    from neuroloop_nodes.decoders.training import train_decoder_without

    ds = work / "dataset"
    generate_dataset(ds, SyntheticConfig.small(seed=5))
    return ds, train_decoder_without(ds, "passive", "ternary", {"001"}, work / "decoder")


def learner_overrides(steps: int, node: bool = False, schedule: str = "every4") -> dict:
    """The same run for both loops (the node names the demonstration settings without ``demos.``)."""
    from neuroloop_nodes.agent.schedule import SCHEDULE_PRESETS

    demos = {"granularity": "ternary", "finetune_threshold": 0.0}
    sched = {f"schedule.{k}": v for k, v in SCHEDULE_PRESETS[schedule].items()}
    return {"total_steps": steps, "seed": 0, "torch_threads": 1, "augmentation.condition": "q_augmentation", **sched,
            **{(k if node else f"demos.{k}"): v for k, v in demos.items()}, "eval.every_steps": 10000,
            "eval.n_episodes": 25, "replay.capacity": 200000}


def run_in_process(ds: Path, work: Path, steps: int, schedule: str) -> dict:
    from neuroloop_nodes.agent.config import LearnerConfig
    from neuroloop_nodes.loop.trainer import Trainer
    from neuroloop_nodes.decoders.crossfit import decode_demonstrations

    demos = [p for p in decode_demonstrations(ds, "passive", "ternary") if p[0].participant == "001"]
    cfg = LearnerConfig().with_overrides({**learner_overrides(steps, schedule=schedule), "demos.dataset_dir": str(ds)})
    tr = Trainer(cfg, work / "inproc", demos=demos, progress=False)
    c0 = time.process_time()
    tr.run()
    print(f"[bench]   in-process CPU seconds: {time.process_time() - c0:.1f}", flush=True)
    # the same measure as the graph's: online steps between the first and the last evaluation row
    first, last = tr.rows[0], tr.rows[-1]
    wall = last["wall_s"] - first["wall_s"]
    steps = last["online_steps"] - first["online_steps"]
    return {"online_steps": steps, "wall_s": wall, "steps_per_s": steps / wall, "updates": int(last["updates"])}


def profile_nodes(procs: dict, out: Path, names=("learner", "sim", "sim_1")) -> list[subprocess.Popen]:
    """py-spy on the named nodes for their whole run (collapsed stacks, ``out/<node>.txt``): where each
    node's CPU goes. It samples without stopping the process (--nonblocking), so it costs a little CPU."""
    import shutil

    spy = shutil.which("py-spy")
    if spy is None:
        sys.exit("--profile needs py-spy on PATH (pip install py-spy)")
    out.mkdir(parents=True, exist_ok=True)
    return [subprocess.Popen([spy, "record", "--nonblocking", "--rate", "40", "--format", "raw", "--pid", str(p.pid),
                              "--output", str(out / f"{n}.txt")], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            for n, p in procs.items() if n in names]


def top_frames(collapsed: Path, n: int = 12) -> list[tuple[str, float]]:
    """The functions holding the most samples at the top of the stack (self time), as shares."""
    from collections import Counter

    self_time, total = Counter(), 0
    for line in collapsed.read_text().splitlines():
        stack, _, count = line.rpartition(" ")
        if not stack or not count.isdigit():
            continue
        leaf = stack.split(";")[-1]
        self_time[leaf] += int(count)
        total += int(count)
    return [(f, c / total) for f, c in self_time.most_common(n)] if total else []


def run_graph(ds: Path, artifact: Path, work: Path, steps: int, participant: bool, schedule: str,
              sims: int = 1, profile: Path | None = None) -> dict:
    work = work / (("graph_participant" if participant else "graph") + (f"_{sims}sims" if sims > 1 else ""))
    work.mkdir(parents=True)
    params = yaml.safe_load((REPO / "neuroloop_nodes/config/loop.yaml").read_text())
    # the small v2 set and its ternary decoder: the recorded participant 001, not loop.yaml's causal 005
    params["fnirs_replay"]["ros__parameters"].update(dataset_dir=str(ds), participants="001", rate_factor=100.0,
                                                     participant="001", participant_model="recorded")
    # loop-wide: the participant watches and the learner waits for its windows, or neither
    params["/**"]["ros__parameters"]["feedback.mode"] = "decoded" if participant else "off"
    params["/**"]["ros__parameters"]["granularity"] = "ternary"  # the benchmark's decoder is ternary
    params["decoder"]["ros__parameters"].update(decoder="mlp", decoder_params="", artifact=str(artifact))
    lp = params["learner"]["ros__parameters"]
    lp.update(learner_overrides(steps, node=True, schedule=schedule))
    lp.update(run_dir=str(work / "graph_run"), log_feedback=True, resume=False,
              n_sims=sims)
    params["sim"]["ros__parameters"]["n_sims"] = sims
    params["recorder"]["ros__parameters"].update(output_dir=str(work / "graph_bag"))
    pfile = work / "params.yaml"
    pfile.write_text(yaml.safe_dump(params))
    env = ros_env(work / "log")
    print(f"[bench]   params {pfile}", flush=True)
    lib = REPO / "ros2_ws/install/neuroloop_nodes/lib/neuroloop_nodes"
    procs = {}
    for name in ("recorder", "learner", "decoder", "sim", "fnirs_replay"):
        log = (work / f"{name}.log").open("wb")
        procs[name] = subprocess.Popen([str(lib / name), "--ros-args", "--params-file", str(pfile)], env=env,
                                       stdout=log, stderr=subprocess.STDOUT)
    sim_params = params["sim"]["ros__parameters"]
    for k in range(1, sims):  # as launch/loop_2sims.graph.yaml starts them: own namespace, shared training topics
        log = (work / f"sim_{k}.log").open("wb")
        args = ["-r", "__node:=sim", "-r", f"__ns:=/sim_{k}", "--params-file", str(pfile), "-p", f"sim_index:={k}",
                "-r", "episodes:=/episodes", "-r", "policy_weights:=/policy_weights",
                "-r", "learner_status:=/learner_status"]
        args += [a for key, v in sim_params.items() for a in ("-p", f"{key}:={v}")]
        procs[f"sim_{k}"] = subprocess.Popen([str(lib / "sim"), "--ros-args", *args], env=env, stdout=log,
                                             stderr=subprocess.STDOUT)
    spies = profile_nodes(procs, profile / work.name) if profile else []
    cpu = {}
    tick = os.sysconf("SC_CLK_TCK")
    while procs["learner"].poll() is None:
        for name, p in procs.items():  # CPU seconds used so far, read while each process is alive
            try:
                f = Path(f"/proc/{p.pid}/stat").read_text().rsplit(")", 1)[1].split()
                cpu[name] = (int(f[11]) + int(f[12])) / tick
            except (FileNotFoundError, IndexError):
                pass
        time.sleep(0.5)
    rc = procs["learner"].wait(timeout=3600)
    for name, p in procs.items():
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
            p.wait(timeout=60)
    for spy in spies:
        spy.wait(timeout=60)
    if rc != 0:
        sys.exit(f"learner failed ({rc}); see {work / 'learner.log'}")
    for f in sorted((profile / work.name).glob("*.txt")) if profile else []:
        print(f"[bench]   profile {f} (self time): " + ", ".join(f"{fn} {100 * x:.0f} %" for fn, x in top_frames(f)),
              flush=True)
    # online throughput: from the first online episode's arrival to the end, as the learner measured it
    import pandas as pd

    rows = pd.read_csv(work / "graph_run" / "eval.csv")
    online = rows["online_steps"].iloc[-1] - rows["online_steps"].iloc[0]
    first, last = rows["wall_s"].iloc[0], rows["wall_s"].iloc[-1]
    out = {"online_steps": int(online), "wall_s": float(last - first), "cpu_s": cpu,
           "updates": int(rows["updates"].iloc[-1]) if "updates" in rows else -1}
    out["steps_per_s"] = out["online_steps"] / out["wall_s"]
    # latency: window publish (bag, source timestamp) -> feedback received by the learner
    from rosbags.highlevel import AnyReader

    from neuroloop_nodes.recording.reader import BagReader

    published = {0: {}, 1: {}}  # by source: recorded windows (injection phase), the participant's (online)
    reader = BagReader(work / "graph_bag")
    with AnyReader([work / "graph_bag"]) as r:
        typ = next(c.msgtype for c in r.connections if c.topic == "/fnirs/windows")
        for m in reader.messages(topics=["/fnirs/windows"]):
            w = r.deserialize(m.data, typ)
            if w.source in published:
                published[w.source][w.window_index] = m.publish_time_ns
    received = {}
    with (work / "graph_run" / "feedback_received.csv").open() as fh:
        for wi, t in csv.reader(fh):
            received.setdefault(int(wi), int(t))
    for source, phase in ((0, "injection"), (1, "online")):
        order = sorted(w for w in published[source] if w in received)
        lat = np.array([(received[w] - published[source][w]) / 1e6 for w in order])
        out[phase] = {"windows": len(published[source]), "n": int(lat.size)}
        if not lat.size:
            continue
        worst = np.argsort(lat)[-5:][::-1]
        print(f"[bench]   {phase} phase, slowest windows (index: ms): "
              + ", ".join(f"{order[i]}: {lat[i]:.1f}" for i in worst)
              + f"; p90 {np.percentile(lat, 90):.1f} ms, p95 {np.percentile(lat, 95):.1f} ms", flush=True)
        out[phase].update(p50=float(np.percentile(lat, 50)), p99=float(np.percentile(lat, 99)))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000, help="env steps per run (injected included)")
    ap.add_argument("--schedule", default="every4", choices=("paper", "her", "every4"),
                    help="update schedule of both loops (agent/config.py SCHEDULE_PRESETS; every4 is ./nl up's)")
    ap.add_argument("--sims", type=int, nargs="+", default=[1],
                    help="sims feeding the learner, one graph run (without the participant) per count, e.g. 1 2")
    ap.add_argument("--rounds", type=int, default=1,
                    help="repeat in-process and graph runs alternately; prints each round's ratios and their median")
    ap.add_argument("--no-participant", action="store_true", help="skip the run with the simulated participant")
    ap.add_argument("--no-inprocess", action="store_true", help="skip the in-process run (only with --profile)")
    ap.add_argument("--profile", type=Path, metavar="DIR",
                    help="record the learner's and the sims' stacks with py-spy into DIR (perturbs the timings)")
    a = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory(prefix="bench_loop_") as tmp:
        work = Path(tmp)
        ds, artifact = make_assets(work)
        from machine import core_scaling

        sc = core_scaling()
        print(f"[bench] core scaling: {sc['processes']} one-thread matmul processes at once do "
              f"{sc['speedup_all_vs_one']:.2f}x the work of one alone (median of {sc['rounds']} rounds: "
              f"{', '.join(f'{r:.2f}' for r in sc['speedup_per_round'])}; {sc['gflops_alone']:.1f} GFLOP/s alone): "
              f"the most any graph of processes can gain over the in-process loop here", flush=True)
        if a.no_inprocess and not a.profile:
            sys.exit("--no-inprocess only with --profile: the ratios need the in-process run")
        # this VM's speed drifts by 1.5x within minutes, so runs alternate, round by round, and each
        # round's ratios are taken within the round: in-process, then each graph, again and again
        rounds = []
        for r in range(a.rounds):
            tag = f"round {r + 1}/{a.rounds}: " if a.rounds > 1 else ""
            print(f"[bench] {tag}schedule {a.schedule}; in-process trainer, {a.steps} steps ...", flush=True)
            inproc = None if a.no_inprocess else run_in_process(ds, work / f"r{r}", a.steps, a.schedule)
            graphs = {}
            for n in a.sims:
                print(f"[bench] {tag}ROS graph ({4 + n} processes, {n} sim{'s' * (n > 1)}), {a.steps} steps ...",
                      flush=True)
                graphs[n] = run_graph(ds, artifact, work / f"r{r}", a.steps, participant=False, schedule=a.schedule,
                                      sims=n, profile=a.profile)
            rounds.append((inproc, graphs))
        if inproc is None:
            return 0
        live = None
        if not a.no_participant:
            print(f"[bench] ROS graph with the simulated participant, {a.steps} steps ...", flush=True)
            live = run_graph(ds, artifact, work / f"r{a.rounds - 1}", a.steps, participant=True, schedule=a.schedule)
    print()
    print(f"schedule {a.schedule}")
    # gradient steps in all: equal work on both sides is what makes the ratio a speed
    print("| run | online env steps | gradient steps | wall s | env steps/s | / in-process |")
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    rows = [("in-process Trainer", inproc)] + [(f"ROS graph, {n} sim{'s' * (n > 1)}, same settings", g)
                                                for n, g in graphs.items()]
    rows += [("ROS graph + simulated participant (online feedback)", live)] if live else []
    for label, g in rows:
        print(f"| {label} | {g['online_steps']} | {g['updates']} | {g['wall_s']:.1f} | {g['steps_per_s']:.0f} | "
              f"{g['steps_per_s'] / inproc['steps_per_s']:.2f} |")
    for label, g in rows[1:]:
        print(f"CPU seconds per node ({label}): " + ", ".join(f"{k} {v:.1f}" for k, v in g["cpu_s"].items()))
    graph = graphs[a.sims[0]]
    ratio = graph["steps_per_s"] / inproc["steps_per_s"]
    print(f"\ngraph ({a.sims[0]} sim) / in-process throughput at the same settings: {ratio:.2f} (goal >= 0.85; "
          f">= 1.2 at the HER schedule)" + (f"; with the simulated participant: "
                                             f"{live['steps_per_s'] / inproc['steps_per_s']:.2f}" if live else ""))
    if a.rounds > 1:
        print(f"\nround by round ({a.rounds} rounds, alternated; the figures above are the last round's):")
        for n in a.sims:
            per = [g[n]["steps_per_s"] / i["steps_per_s"] for i, g in rounds]
            print(f"  graph, {n} sim{'s' * (n > 1)} / in-process: median {np.median(per):.2f} "
                  f"({', '.join(f'{x:.2f}' for x in per)})")
        if len(a.sims) > 1:
            n0, n1 = a.sims[0], a.sims[-1]
            per = [g[n1]["steps_per_s"] / g[n0]["steps_per_s"] for _, g in rounds]
            print(f"  {n1} sims / {n0} sim: median {np.median(per):.2f} ({', '.join(f'{x:.2f}' for x in per)})")
    for label, g, phase, goal in [("graph", graph, "injection", 20.0)] + (
            [("with the participant", live, "injection", 20.0), ("with the participant", live, "online", 1000.0)]
            if live else []):
        lat = g[phase]
        if "p99" not in lat:
            print(f"window publish -> feedback in learner ({label}, {phase} phase): no windows received")
            continue
        print(f"window publish -> feedback in learner ({label}, {phase} phase), 100x replay, {lat['n']} of "
              f"{lat['windows']} windows: p50 {lat['p50']:.2f} ms, p99 {lat['p99']:.2f} ms (goal p99 < {goal:g} ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
