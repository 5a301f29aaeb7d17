#!/usr/bin/env python3
"""Fingerprints of a run's outputs, to show a restructuring left them byte-identical (issue 38 item 6).

Runs, from one small synthetic dataset, for the same seeds:
  trainer    ``learn train`` on FetchReach at the HER schedule (env-step unit, the trainer's loop);
  pipelined  the same with ``schedule.overlap`` (the trainer's second loop);
  closed     the in-process closed loop: demonstrations injected with the decoded bonus, the causal
             participant's decoded online feedback (episode unit, updates during injection);
  graph      (``--graph``) a short run of the ROS graph (``./nl launch neuroloop_nodes loop``, config/
             loop.yaml on the same dataset and decoder bundle), its bag read back with rosbags;
and prints one sha256 per output file: results.csv, eval.csv (both without the run name and wall
time), applied.json, injection.json, closed_loop.json (without times) and checkpoint.pt's tensors and
counters; for the graph, per topic of its bag whose content does not depend on DDS timing: the replayed
recording's windows, the demonstrations and the decoder's feedback on those windows (without stamps
and latencies). What the graph learns depends on when messages arrive, so its learner's files and the
online topics are not fingerprinted. ``--code DIR`` runs the graph of another checkout (its own
ros2_ws, built by its ``./nl setup``): the reference written before a change. ``--compare REF.json`` exits 1 naming every file that differs. The committed reference is
``docs/results/byte_identity/<cpu>.json``; the float path is the CPU's, so compare on the CPU that
wrote it.

  .venv/bin/python scripts/byte_identity.py --out /tmp/bi --json docs/results/byte_identity/HOST.json
  .venv/bin/python scripts/byte_identity.py --out /tmp/bi --compare docs/results/byte_identity/HOST.json
  .venv/bin/python scripts/byte_identity.py --out /tmp/bi --graph --compare ...   # with the graph (~2 min more)
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
VOLATILE_COLUMNS = ("wall_s", "run", "time_s", "cpu_s")
VOLATILE_KEYS = ("wall_s", "seconds", "time_s", "elapsed_s", "started", "finished", "out", "run_dir", "dataset",
                 "decoder", "cpu_s", "timestamp")
TRAINER_SETS = ["env_id=FetchReach-v4", "torch_threads=1", "replay.capacity=20000", "ddpg.actor_hidden=[64]",
                "ddpg.critic_hidden=[64]", "eval.n_episodes=5", "eval.every_steps=1000", "total_steps=3000",
                "augmentation.condition=none", "seed=5"]


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def _csv(path: Path) -> str:
    import pandas as pd

    df = pd.read_csv(path)
    df = df.drop(columns=[c for c in VOLATILE_COLUMNS if c in df.columns])
    return _sha(df.to_csv(index=False).encode())


def _json(path: Path) -> str:
    def strip(v):
        if isinstance(v, dict):
            return {k: strip(x) for k, x in v.items() if k not in VOLATILE_KEYS}
        if isinstance(v, list):
            return [strip(x) for x in v]
        return v

    return _sha(json.dumps(strip(json.loads(path.read_text())), sort_keys=True).encode())


def _checkpoint(path: Path) -> str:
    """The learned state, not the file's bytes: tensors, optimiser state, RNG states and counters
    (the file also holds the config, whose run-specific paths differ between checkouts)."""
    import numpy as np
    import torch

    d = torch.load(path, map_location="cpu", weights_only=False)
    h = hashlib.sha256()

    def feed(v, key=""):
        if key in ("config", "rows", "wall_s", "run_name", "extra"):
            return
        if isinstance(v, dict):
            for k in sorted(v, key=str):
                h.update(str(k).encode())
                feed(v[k], str(k))
        elif isinstance(v, (list, tuple)):
            for x in v:
                feed(x)
        elif isinstance(v, torch.Tensor):
            h.update(v.detach().cpu().contiguous().numpy().tobytes())
        elif isinstance(v, np.ndarray):
            h.update(np.ascontiguousarray(v).tobytes())
        else:
            h.update(repr(v).encode())

    feed(d)
    return h.hexdigest()[:16]


def _message_digest(h, msg, skip=("header", "recording_stamp_wall", "decode_latency_ms", "step_times",
                                     "policy_version")) -> None:
    """A message's fields in order, numbers as bytes, timing fields left out."""
    import numpy as np

    if hasattr(msg, "__dataclass_fields__"):
        for name in msg.__dataclass_fields__:
            if name not in skip:
                h.update(name.encode())
                _message_digest(h, getattr(msg, name), skip)
    elif isinstance(msg, np.ndarray):
        h.update(np.ascontiguousarray(msg).tobytes())
    elif isinstance(msg, (list, tuple)):
        for x in msg:
            _message_digest(h, x, skip)
    else:
        h.update(repr(msg).encode())


def bag_fingerprint(bag: Path) -> dict[str, str]:
    """The graph bag's topics whose content is the replay's and the decoder's alone, each in its own order."""
    from rosbags.highlevel import AnyReader

    msgs: dict[str, list] = {}
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            msgs.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    recorded = sorted((w for w in msgs.get("/fnirs/windows", []) if w.source == 0), key=lambda w: w.window_index)
    keep = {w.window_index for w in recorded}
    feedback = sorted((f for f in msgs.get("/neural_feedback", []) if f.window_index in keep),
                      key=lambda f: f.window_index)
    demos = sorted((e for e in msgs.get("/demonstrations", [])), key=lambda e: (e.participant, e.sequence_index))
    out = {}
    for name, items in (("fnirs_windows_recorded", recorded), ("demonstrations", demos),
                        ("neural_feedback_recorded", feedback)):
        h = hashlib.sha256()
        for m in items:
            _message_digest(h, m)
        out[name] = f"{len(items)}:{h.hexdigest()[:16]}"
    return out


def fingerprint(run: Path) -> dict[str, str]:
    if (run / "bag").is_dir():
        return bag_fingerprint(run / "bag")
    out = {}
    for name, fn in (("results.csv", _csv), ("eval.csv", _csv), ("applied.json", _json),
                     ("injection.json", _json), ("closed_loop.json", _json), ("checkpoint.pt", _checkpoint)):
        if (run / name).is_file():
            out[name] = fn(run / name)
    return out


def _run(cmd: list[str], label: str) -> None:
    env = dict(os.environ, PYTHONPATH=str(REPO / "neuroloop_nodes"), OMP_NUM_THREADS="1")
    t0 = time.perf_counter()
    print(f"[byte_identity] {label}: {' '.join(cmd[2:5])} ...", file=sys.stderr, flush=True)
    p = subprocess.run(cmd, env=env, cwd=REPO, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"byte_identity: {label} failed (exit {p.returncode}):\n{p.stderr[-3000:]}")
    print(f"[byte_identity] {label}: done in {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)


def run_graph(work: Path, ds: Path, dec: Path, code: Path) -> Path:
    """A short run of ``code``'s graph (config/loop.yaml: the causal participant 001 of the small dataset
    watching, the decoded feedback shown, not applied) into work/graph; its bag in work/graph/bag."""
    import yaml

    out = work / "graph"
    params = yaml.safe_load((code / "neuroloop_nodes" / "config" / "loop.yaml").read_text())
    p = {k: v["ros__parameters"] for k, v in params.items()}
    p["fnirs_replay"].update(dataset_dir=str(ds), participants="001", participant="001")
    p["decoder"].update(artifact=str(dec))
    p["learner"].update({"run_dir": str(out / "run"), "resume": False, "total_steps": 3000,
                         "eval.every_steps": 100000, "eval.n_episodes": 2})
    p["recorder"].update(output_dir=str(out / "bag"))
    out.mkdir(parents=True)
    (out / "params.yaml").write_text(yaml.safe_dump(params))
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(40 + os.getpid() % 60),
               ROS_LOG_DIR=str(out / "roslog"), OMP_NUM_THREADS="1")
    env.pop("PYTHONPATH", None)  # the checkout's own workspace, not this one's package
    t0 = time.perf_counter()
    print(f"[byte_identity] graph: {code}/nl launch neuroloop_nodes loop ...", file=sys.stderr, flush=True)
    try:
        p = subprocess.run([str(code / "nl"), "launch", "--grace-s", "60", "neuroloop_nodes", "loop",
                            f"params_file:={out / 'params.yaml'}"], env=env, cwd=code, capture_output=True,
                           text=True, timeout=900)
    except subprocess.TimeoutExpired:
        sys.exit("byte_identity: graph did not finish within 900 s")
    (out / "launch.log").write_text(p.stdout + p.stderr)
    if p.returncode != 0 or not (out / "bag").is_dir():
        sys.exit(f"byte_identity: graph failed (exit {p.returncode}); {out / 'launch.log'}:\n{(p.stdout + p.stderr)[-3000:]}")
    print(f"[byte_identity] graph: done in {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    return out


def make_runs(work: Path, graph: bool = False, code: Path | None = None) -> dict[str, Path]:
    """The runs, from one dataset and decoder kept in ``work``; with ``code`` (another checkout) its graph alone."""
    py = sys.executable
    sys.path.insert(0, str(REPO / "neuroloop_nodes"))
    from neuroloop_nodes.data.synthetic import SyntheticConfig, generate_dataset
    from neuroloop_nodes.decoders.training import train_per_participant

    work.mkdir(parents=True, exist_ok=True)
    ds = work / "dataset"
    if not (ds / "SYNTHETIC_DATASET.json").is_file():
        generate_dataset(ds, SyntheticConfig.small(seed=3, response="causal"))
    dec = work / "decoder" / "per_participant"
    if not dec.with_suffix(".json").is_file():
        dec = train_per_participant(ds, "passive", "continuous", "calibrated", dec, member_decoder="lda")
    if code is not None:
        return {"graph": run_graph(work, ds, dec, code)}
    runs = {"trainer": work / "trainer", "pipelined": work / "pipelined", "closed": work / "closed"}
    sets = [x for s in TRAINER_SETS for x in ("--set", s)]
    _run([py, "-m", "neuroloop_nodes.loop.train_cli", "train", "--out", str(runs["trainer"]), "--no-progress",
          "--schedule", "her", *sets], "trainer")
    _run([py, "-m", "neuroloop_nodes.loop.train_cli", "train", "--out", str(runs["pipelined"]), "--no-progress",
          "--schedule", "her", *sets, "--set", "schedule.overlap=true"], "pipelined")
    closed_sets = ["total_steps=3000", "eval.every_steps=1000", "eval.n_episodes=5", "torch_threads=1", "seed=5",
                   f"demos.dataset_dir={ds}", "demos.task=passive", "demos.granularity=continuous",
                   "demos.decoder=lda", "demos.fitting=calibrated", "augmentation.condition=q_augmentation",
                   "augmentation.online_centre=true", "augmentation.centre=true", "augmentation.online_centring=online",
                   "augmentation.labels=constant", "feedback.credit=response",
                   "schedule.every=2", "schedule.gradient_steps=5"]
    _run([py, "-m", "neuroloop_nodes.loop.train_cli", "train", "--feedback", "decoded", "--dataset", str(ds),
          "--decoder", str(dec), "--participant", "001", "--out", str(runs["closed"]),
          "--no-progress", *[x for s in closed_sets for x in ("--set", s)]], "closed")
    if graph:
        runs["graph"] = run_graph(work, ds, dec, REPO)
    return runs


def _reference(path: str, flag: str) -> dict:
    try:
        ref = json.loads(Path(path).read_text())
        if not isinstance(ref["runs"], dict):
            raise TypeError("'runs' is not a mapping")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        sys.exit(f"byte_identity: {flag} {path}: not a reference written by --json ({exc})")
    return ref


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, help="work directory (its runs are remade; the dataset is kept)")
    ap.add_argument("--json", help="write the fingerprints here")
    ap.add_argument("--compare", help="a reference written by --json: exit 1 where a fingerprint differs")
    ap.add_argument("--graph", action="store_true", help="also a short run of the ROS graph (needs ./nl setup)")
    ap.add_argument("--code", help="run only the graph, of this other checkout (built by its ./nl setup): a "
                    "reference made before a change; with --add-to")
    ap.add_argument("--add-to", help="add these runs' fingerprints to this reference (written by --json)")
    a = ap.parse_args(argv)
    # both references are read before two minutes of runs
    ref = _reference(a.compare, "--compare") if a.compare else None
    ref_add = _reference(a.add_to, "--add-to") if a.add_to else None
    work = Path(a.out)
    code = Path(a.code).resolve() if a.code else None
    if code is not None and not (code / "nl").is_file():
        sys.exit(f"byte_identity: --code {a.code}: not a NeuroLoop checkout (no ./nl there)")
    for r in ("trainer", "pipelined", "closed", "graph"):
        if (work / r).exists():
            import shutil

            shutil.rmtree(work / r)
    runs = make_runs(work, a.graph, code)
    cpu = next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                if ln.startswith("model name")), "unknown")
    fam = [ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
           if ln.startswith(("cpu family", "model\t"))][:2]
    got = {"cpu": f"{cpu} family {fam[0]} model {fam[1]}" if len(fam) == 2 else cpu,
           "runs": {k: fingerprint(v) for k, v in runs.items()}}
    text = json.dumps(got, indent=2)
    print(text)
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(text + "\n")
    if ref_add is not None:
        ref_add["runs"].update(got["runs"])
        if ref_add.get("cpu") != got["cpu"]:
            sys.exit(f"byte_identity: --add-to {a.add_to} was written on {ref_add.get('cpu')!r}, this is {got['cpu']!r}")
        Path(a.add_to).write_text(json.dumps(ref_add, indent=2) + "\n")
    if a.compare:
        if ref.get("cpu") != got["cpu"]:
            print(f"byte_identity: the reference was written on {ref.get('cpu')!r}, this is {got['cpu']!r}: "
                  "floats may differ for that reason alone", file=sys.stderr)
        skipped = [r for r in ref["runs"] if r not in got["runs"]]  # e.g. the graph without --graph
        diff = [f"{r}/{f}" for r in ref["runs"] if r in got["runs"] for f in ref["runs"][r]
                if got["runs"][r].get(f) != ref["runs"][r][f]]
        missing = [f"{r}/{f}" for r in got["runs"] for f in got["runs"][r] if f not in ref["runs"].get(r, {})]
        if diff:
            print("byte_identity: DIFFERENT: " + ", ".join(diff), file=sys.stderr)
            return 1
        print(f"byte_identity: identical to {a.compare} ({sum(len(ref['runs'][r]) for r in got['runs'] if r in ref['runs'])} files"
              + (f"; not in the reference: {', '.join(missing)}" if missing else "")
              + (f"; not run here: {', '.join(skipped)}" if skipped else "") + ")", file=sys.stderr)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        sys.exit(print("byte_identity: stopped (Ctrl-C); rerun to remake the runs", file=sys.stderr) or 130)
