"""Chaos soak: the full graph at 100x while a seeded schedule kills and restarts nodes (not in CI).

    .venv/bin/python benchmarks/chaos_soak.py --minutes 20 --seed 0 [--out runs/soak_<stamp>]
        [--dataset DIR --artifact PATH]   (default: a --small SYNTHETIC dataset and a ternary
                                            decoder trained without participant 001, made here)

The five nodes run as processes (as `./nl launch` starts them) on a domain of
their own, traffic on loopback. Every 25-50 s (seeded) one fault is injected,
round-robin over a seeded order so each kind recurs: ``kill -9`` of the
decoder, the sim or the recorder, each restarted after a seeded 1-8 s
downtime (a restarted recorder writes a new bag), or ``kill -9`` of the
learner, restarted with ``resume: true`` from its checkpoint. At the end the
producers stop first, the learner drains and stops, then the recorder.

End checks (the table printed at the end, also written to soak.json):
- every bag (recovered where a kill left it unfinished; backups kept) opens in
  ``rosbags`` and ``mcap-ros2-support`` with the counts our reader scanned;
- windows: published (by index, from the bags), recorded, decoded, and for
  those the learner waits on (named by a demonstration or sent by the
  simulated participant) how many got no feedback versus the learner's
  ``feedback_missing``;
- episodes: every episode a sim published (per sim run, ids restart at 0) is
  in the learner's count or counted (backlog / held at the end);
- the learner: each resume restarted from the step count of the checkpoint it
  read; the final checkpoint's counters agree (env = online + injected,
  online = 50 x episodes) and its evaluations are at increasing step counts;
- no process leaked (none left whose command line names this run's parameter files).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
INSTALL = REPO / "ros2_ws" / "install"
EXE = INSTALL / "neuroloop_nodes" / "lib" / "neuroloop_nodes"
ORDER = ("recorder", "learner", "decoder", "sim", "fnirs_replay")
FAULTS = ("decoder", "sim", "recorder", "learner")


def ros_env(domain: int, log_dir: Path) -> dict[str, str]:
    out = subprocess.run(["bash", "-c", f"set +u; source {INSTALL / 'setup.bash'} && env -0"],
                         capture_output=True, check=True).stdout
    env = dict(item.split("=", 1) for item in out.decode().split("\0") if "=" in item)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain), ROS_LOG_DIR=str(log_dir),
               PYTHONUNBUFFERED="1", RCUTILS_LOGGING_BUFFERED_STREAM="0", OMP_NUM_THREADS="1")
    return env


class Proc:
    def __init__(self, name: str, k: int, args: list[str], env: dict, logs: Path):
        self.name, self.k = name, k
        self.log = logs / f"{name}-{k}.log"
        self._fh = self.log.open("wb")
        self.proc = subprocess.Popen([str(EXE / name), *args], env=env, stdout=self._fh, stderr=subprocess.STDOUT,
                                     cwd=REPO)

    def text(self) -> str:
        self._fh.flush()
        return self.log.read_text(errors="replace")

    def wait_for(self, pattern: str, timeout: float) -> re.Match | None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            m = re.search(pattern, self.text())
            if m or self.proc.poll() is not None:
                return m or re.search(pattern, self.text())
            time.sleep(0.1)
        return None

    def kill9(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(30)

    def stop(self, timeout: float = 60.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            return -9


def make_assets(out: Path, dataset: str | None, artifact: str | None) -> tuple[Path, Path]:
    if dataset and artifact:
        return Path(dataset), Path(artifact)
    sys.path.insert(0, str(REPO / "neuroloop_nodes"))
    from neuroloop_nodes.data.synthetic import SyntheticConfig, generate_dataset
    from neuroloop_nodes.decoders.training import train_decoder_without

    ds = Path(dataset) if dataset else out / "data"
    if not dataset:
        print(f"[soak] generating a --small SYNTHETIC dataset in {ds}", flush=True)
        generate_dataset(ds, SyntheticConfig.small(seed=3))
    art = Path(artifact) if artifact else train_decoder_without(ds, "passive", "ternary", {"001"}, out / "decoder_ternary")
    return ds, art


def write_params(out: Path, ds: Path, art: Path) -> Path:
    params = yaml.safe_load((REPO / "neuroloop_nodes/config/loop.yaml").read_text())
    params["/**"]["ros__parameters"]["granularity"] = "ternary"
    params["fnirs_replay"]["ros__parameters"].update(dataset_dir=str(ds), participants="001")
    params["decoder"]["ros__parameters"].update(decoder="mlp", decoder_params="", artifact=str(art))
    params["learner"]["ros__parameters"].update({
        "run_dir": str(out / "run"), "resume": True, "total_steps": 10**9, "eval.every_steps": 5000,
        "eval.n_episodes": 5, "checkpoint_period_s": 5.0, "replay.capacity": 200_000, "log_feedback": True})
    params["recorder"]["ros__parameters"].update(flush_interval_s=0.2)
    p = out / "params.yaml"
    p.write_text(yaml.safe_dump(params))
    return p


def checkpoint_steps(path: Path) -> int | None:
    if not path.exists():
        return None
    import torch

    try:
        return int(torch.load(path, map_location="cpu", weights_only=False)["counters"]["env_steps"])
    except Exception:  # noqa: BLE001 - mid-replace; the caller retries
        return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None)
    ap.add_argument("--dataset")
    ap.add_argument("--artifact")
    ap.add_argument("--period", type=float, nargs=2, default=(25.0, 50.0), help="seconds between faults (uniform)")
    a = ap.parse_args(argv)
    out = Path(a.out or REPO / "runs" / f"soak_{time.strftime('%Y%m%d_%H%M%S')}").resolve()
    (out / "logs").mkdir(parents=True, exist_ok=True)
    (out / "bags").mkdir(exist_ok=True)
    rng = random.Random(a.seed)
    env = ros_env(150 + (a.seed * 7 + os.getpid()) % 80, out / "roslog")
    ds, art = make_assets(out, a.dataset, a.artifact)
    params = write_params(out, ds, art)
    incarnation: dict[str, int] = defaultdict(int)
    procs: dict[str, Proc] = {}
    every: list[Proc] = []

    def start(name: str) -> Proc:
        k = incarnation[name]
        incarnation[name] += 1
        pfile = params
        if name == "recorder":  # each recorder run writes its own bag (node-specific file entries beat -p)
            doc = yaml.safe_load(params.read_text())
            doc["recorder"]["ros__parameters"]["output_dir"] = str(out / "bags" / f"rec_{k}")
            pfile = out / f"params_recorder_{k}.yaml"
            pfile.write_text(yaml.safe_dump(doc))
        args = ["--ros-args", "--params-file", str(pfile)]
        p = Proc(name, k, args, env, out / "logs")
        procs[name] = p
        every.append(p)
        return p

    faults: list[dict] = []
    codes: dict[str, int] = {}
    t0 = time.monotonic()
    print(f"[soak] {out}: {a.minutes} min, seed {a.seed}, domain {env['ROS_DOMAIN_ID']}", flush=True)
    try:
        for n in ORDER:
            start(n)
        for n in ORDER:
            if not procs[n].wait_for("ready", 120):
                raise RuntimeError(f"{n} did not start:\n{procs[n].text()[-3000:]}")
        end = t0 + a.minutes * 60
        order = list(FAULTS)
        rng.shuffle(order)
        i = 0
        while True:
            gap = rng.uniform(*a.period)
            if time.monotonic() + gap > end:
                time.sleep(max(0.0, end - time.monotonic()))  # the graph runs the full --minutes
                break
            time.sleep(gap)
            name = order[i % len(order)]
            i += 1
            down = rng.uniform(1.0, 8.0)
            f = {"t_s": round(time.monotonic() - t0, 1), "node": name, "signal": "SIGKILL", "down_s": round(down, 1)}
            for n, p in procs.items():  # a node that died on its own is a finding, not a fault we injected
                if p.proc.poll() is not None:
                    f.setdefault("found_dead", []).append(f"{n}-{p.k} (exit {p.proc.returncode})")
            if name == "learner":
                ck = out / "run" / "checkpoint.pt"
                before = None
                for _ in range(50):
                    before = checkpoint_steps(ck)
                    if before is not None:
                        break
                    time.sleep(0.1)
                procs[name].kill9()
                f["checkpoint_steps"] = checkpoint_steps(ck)
            else:
                procs[name].kill9()
            time.sleep(down)
            t_restart = time.monotonic()
            p = start(name)
            ok = p.wait_for("ready", 180)
            f["restart_s"] = round(time.monotonic() - t_restart, 1)
            f["ready"] = bool(ok)
            if name == "learner":
                m = p.wait_for(r"resumed from .*checkpoint.pt: (\d+) env steps", 60)
                f["resumed_steps"] = int(m.group(1)) if m else None
                f["resume_consistent"] = m is not None and f["checkpoint_steps"] == f["resumed_steps"]
            faults.append(f)
            print(f"[soak] {f}", flush=True)
        # the end: producers first, the learner drains, the recorder last
        for n in ("fnirs_replay", "sim"):
            codes[n] = procs[n].stop()
        last, stable = -1, 0
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and stable < 5:  # learner output quiet for ~5 s
            size = procs["learner"].log.stat().st_size
            stable = stable + 1 if size == last else 0
            last = size
            time.sleep(1.0)
        for n in ("learner", "decoder", "recorder"):
            codes[n] = procs[n].stop(90)
    finally:
        for p in every:
            if p.proc.poll() is None:
                p.proc.kill()
                p.proc.wait()
    wall = time.monotonic() - t0
    report = check(out, params, faults, codes, every, wall)
    (out / "soak.json").write_text(json.dumps(report, indent=2, default=str))
    print_table(report)
    return 0 if report["clean"] else 1


def check(out: Path, params: Path, faults: list[dict], codes: dict, every: list[Proc], wall: float) -> dict:
    sys.path.insert(0, str(REPO / "neuroloop_nodes"))
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.highlevel import AnyReader

    from neuroloop_nodes.agent.learner import Learner
    from neuroloop_nodes.recording.reader import BagReader
    from neuroloop_nodes.recording.recover import recover

    problems: list[str] = []
    # -- bags --------------------------------------------------------------------------------------
    bags = []
    windows: dict[int, int] = {}  # window index -> source
    named: set[int] = set()  # windows some demonstration names
    feedback: set[int] = set()
    episodes: dict[int, int] = {}  # sim stamp (ns) -> episode id
    for d in sorted((out / "bags").iterdir()):
        if not d.is_dir():
            continue
        scan = BagReader(d).scan()
        b = {"bag": d.name, "complete": scan.complete, "messages": scan.message_count}
        if not scan.complete:
            rep = recover(d)
            b.update(recovered=True, kept=rep.messages, dropped_bytes=rep.dropped_bytes,
                     backups=[x.name for x in rep.backups], lost_vs_metadata=rep.lost_vs_metadata)
        try:
            with AnyReader([d]) as r:
                n_rosbags = 0
                for con, _, raw in r.messages():
                    n_rosbags += 1
                    if con.topic not in ("/fnirs/windows", "/neural_feedback", "/episodes", "/demonstrations"):
                        continue
                    m = r.deserialize(raw, con.msgtype)
                    if con.topic == "/fnirs/windows":
                        windows[int(m.window_index)] = int(m.source)
                    elif con.topic == "/neural_feedback":
                        feedback.add(int(m.window_index))
                    elif con.topic == "/episodes":
                        episodes[m.header.stamp.sec * 10**9 + m.header.stamp.nanosec] = int(m.episode_id)
                    else:
                        named.update(int(w) for w in m.window_indices if w >= 0)
            n_mcap = sum(1 for _ in read_ros2_messages(str(BagReader(d).mcap_path)))
        except Exception as exc:  # noqa: BLE001 - a bag a reader cannot open is a finding
            problems.append(f"bag {d.name}: unreadable ({exc})")
            n_rosbags = n_mcap = -1
        b.update(rosbags=n_rosbags, mcap_ros2=n_mcap, scanned=BagReader(d).scan().message_count)
        if not (n_rosbags == n_mcap == b["scanned"]):
            problems.append(f"bag {d.name}: readers disagree ({n_rosbags} rosbags, {n_mcap} mcap, {b['scanned']} scanned)")
        bags.append(b)
    # -- the learner's end state -------------------------------------------------------------------
    ck = Learner.read_checkpoint(out / "run" / "checkpoint.pt")
    c, extra = ck["counters"], ck["extra"]
    counters = extra.get("counters", {})
    if c["env_steps"] != c["online_steps"] + c["injected_steps"]:
        problems.append(f"env_steps {c['env_steps']} != online {c['online_steps']} + injected {c['injected_steps']}")
    if c["online_steps"] != 50 * c["episodes"]:
        problems.append(f"online_steps {c['online_steps']} != 50 x {c['episodes']} episodes")
    steps = [r["env_steps"] for r in extra.get("rows", [])]
    if steps != sorted(steps) or len(set(steps)) != len(steps):
        problems.append(f"evaluation step counts not increasing: {steps}")
    for f in faults:
        if f["node"] == "learner" and not f.get("resume_consistent"):
            problems.append(f"learner resume at {f['t_s']} s: checkpoint {f.get('checkpoint_steps')} vs resumed "
                            f"{f.get('resumed_steps')}")
        if not f.get("ready"):
            problems.append(f"{f['node']} restart at {f['t_s']} s never got ready")
        for dead in f.get("found_dead", []):
            problems.append(f"{dead} had died on its own before the fault at {f['t_s']} s")
    # -- windows -----------------------------------------------------------------------------------
    published = max(windows) + 1 if windows else 0
    waited = {w for w, src in windows.items() if src == 1} | named
    no_fb_waited = waited - feedback
    win = {"published": published, "recorded": len(windows), "not_recorded": published - len(windows),
           "decoded_in_bags": len(feedback & set(windows)), "waited_on": len(waited),
           "waited_on_without_feedback_in_bags": len(no_fb_waited),
           "learner_feedback_missing": int(counters.get("feedback_missing", 0)),
           "learner_feedback_applied_steps": int(counters.get("feedback_applied", 0))}
    # -- episodes ----------------------------------------------------------------------------------
    ordered = [episodes[s] for s in sorted(episodes)]
    runs, cur = [], -1
    for eid in ordered:  # a sim run: ids increase; a restart begins again at 0
        if eid <= cur:
            runs.append(cur + 1)
        cur = eid
    if ordered:
        runs.append(cur + 1)
    sim_published = sum(runs)
    held = len(extra.get("backlog", []))
    ep = {"sim_runs": len(runs), "published_by_ids": sim_published, "recorded": len(episodes),
          "learned": int(c["episodes"]), "in_backlog_at_end": held,
          "redelivered_copies_dropped": int(counters.get("episodes_redelivered", 0))}
    ep["unaccounted"] = sim_published - ep["learned"] - held
    if ep["unaccounted"] != 0:
        problems.append(f"episodes: {sim_published} published, {ep['learned']} learned + {held} waiting: "
                        f"{ep['unaccounted']} unaccounted")
    # -- processes ---------------------------------------------------------------------------------
    leaked = []
    for pid_dir in Path("/proc").iterdir():
        if pid_dir.name.isdigit():
            try:
                if str(out) + "/params" in (pid_dir / "cmdline").read_bytes().decode(errors="replace"):
                    leaked.append(int(pid_dir.name))
            except OSError:
                pass
    if leaked:
        problems.append(f"processes left running: {leaked}")
    bad_exit = {n: rc for n, rc in codes.items() if rc != 0}
    if bad_exit:
        problems.append(f"non-zero exit at the end: {bad_exit}")
    tracebacks = [p.log.name for p in every if "Traceback" in p.text()]
    if tracebacks:
        problems.append(f"tracebacks in {tracebacks}")
    return {"out": str(out), "wall_s": round(wall, 1), "faults": faults, "bags": bags, "windows": win,
            "episodes": ep, "learner": {k: int(v) for k, v in c.items()}, "evaluations": steps,
            "exit_codes": codes, "leaked": leaked, "problems": problems, "clean": not problems}


def print_table(r: dict) -> None:
    print(f"\nchaos soak {r['out']} ({r['wall_s'] / 60:.1f} min)\n")
    kinds = defaultdict(list)
    for f in r["faults"]:
        kinds[f["node"]].append(f)
    print("| fault (kill -9 + restart) | times | downtime s (mean) | restart to ready s (mean) | note |")
    print("| --- | --- | --- | --- | --- |")
    for node, fs in sorted(kinds.items()):
        note = ""
        if node == "learner":
            note = "resumed at the checkpoint's step count: " + ", ".join(
                f"{f.get('checkpoint_steps')}->{f.get('resumed_steps')}" for f in fs)
        print(f"| {node} | {len(fs)} | {sum(f['down_s'] for f in fs) / len(fs):.1f} | "
              f"{sum(f['restart_s'] for f in fs) / len(fs):.1f} | {note} |")
    w, e = r["windows"], r["episodes"]
    print("\n| what | count |\n| --- | --- |")
    for k, v in {**{f"windows {k}": v for k, v in w.items()}, **{f"episodes {k}": v for k, v in e.items()}}.items():
        print(f"| {k.replace('_', ' ')} | {v} |")
    print(f"| learner env steps (final checkpoint) | {r['learner']['env_steps']} |")
    print(f"| evaluations | {len(r['evaluations'])} |")
    print("\n| bag | complete | recovered | messages kept | rosbags / mcap-ros2 read |\n| --- | --- | --- | --- | --- |")
    for b in r["bags"]:
        print(f"| {b['bag']} | {b['complete']} | {b.get('recovered', False)} | {b['scanned']} | "
              f"{b['rosbags']} / {b['mcap_ros2']} |")
    print(f"\nleaked processes: {r['leaked'] or 'none'}; exit codes at the end: {r['exit_codes']}")
    print("CLEAN: nothing unaccounted" if r["clean"] else "PROBLEMS:\n  " + "\n  ".join(r["problems"]))


if __name__ == "__main__":
    raise SystemExit(main())
