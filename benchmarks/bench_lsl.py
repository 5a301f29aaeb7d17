"""Benchmark: the live LSL path's latency, drops and CPU, with the player at 1x and 10x.

For each rate, a real graph (fnirs_replay with source: lsl, decoder (LDA, trained at start),
learner, sim) and the LSL player as separate processes; this process listens to the windows.
Per window:
- sample -> window published: from the moment the player pushed the sample that completed
  the window (the first one at or after its last grid point; the player logs each burst's push)
  to the window's publication by fnirs_replay (its header stamp);
- end -> published: from the window's last grid point (its time on the stream clock, mapped to
  the wall clock through the player's push log) to publication: adds the wait for the burst;
- sample -> feedback published: to the decoder's publication of the window's feedback;
- sample -> feedback in the learner: to the learner's receipt of the window's feedback
  (feedback_received.csv);
- dropped: windows published but never received as feedback by the learner; late: windows
  published more than one window hop (5 grid samples / rate) after their completing sample;
- CPU per stream: CPU seconds per wall second of fnirs_replay, the decoder and the player
  while streaming (/proc/<pid>/stat).
Runs inside a private network namespace when it may (root): nothing can leave the machine.

    scripts/setup.sh && .venv/bin/python benchmarks/bench_lsl.py [--seconds 40] [--rates 1 10] [--json FILE]
(it sources ros2_ws/install/setup.bash itself)
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "neuroloop_nodes"))
sys.path.insert(0, str(REPO / "benchmarks"))

from machine import ros_env as _ros_env  # noqa: E402
EXE = REPO / "ros2_ws/install/neuroloop_nodes/lib/neuroloop_nodes"


def ros_env(log_dir: Path) -> dict[str, str]:
    return _ros_env(log_dir, 40, 20)


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process (seconds)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def cpu_model() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown"


def percentiles(x) -> dict:
    x = np.asarray(x, float)
    if x.size == 0:
        return {"n": 0}
    return {"n": int(x.size), "p50_ms": round(float(np.percentile(x, 50)) * 1e3, 2),
            "p99_ms": round(float(np.percentile(x, 99)) * 1e3, 2), "max_ms": round(float(x.max()) * 1e3, 2)}


class WindowListener:
    """Records every FnirsWindow: index, stream end time, publish stamp, episode it names."""

    def __init__(self, env: dict[str, str]):
        os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from neuroloop_msgs.msg import FnirsWindow, NeuralFeedback
        from neuroloop_nodes.nodes.qos import TOPIC_FEEDBACK, TOPIC_WINDOWS, TRAINING_DATA

        rclpy.init()
        self.node = rclpy.create_node("bench_lsl_listener")
        self.rows: list[tuple] = []
        self.decoded: dict[int, float] = {}  # window index -> the decoder's publish stamp
        self.node.create_subscription(FnirsWindow, TOPIC_WINDOWS, self._cb, TRAINING_DATA)
        self.node.create_subscription(NeuralFeedback, TOPIC_FEEDBACK, self._fb, TRAINING_DATA)
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(self.node)
        self.stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _cb(self, m) -> None:
        self.rows.append((int(m.window_index), m.recording_stamp.sec + m.recording_stamp.nanosec * 1e-9,
                          m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, int(m.episode_id), int(m.source)))

    def _fb(self, m) -> None:
        self.decoded.setdefault(int(m.window_index), m.header.stamp.sec + m.header.stamp.nanosec * 1e-9)

    def _spin(self) -> None:
        while not self.stop:
            self.ex.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        import rclpy

        self.stop = True
        self.thread.join(2)
        self.node.destroy_node()
        rclpy.try_shutdown()


def params_file(work: Path, dataset: Path, rate: float, stream: str) -> Path:
    from neuroloop_nodes.tools.prepare import merge_params

    base = yaml.safe_load((REPO / "neuroloop_nodes/config/loop.yaml").read_text())
    p = merge_params(base, yaml.safe_load((REPO / "neuroloop_nodes/config/lsl.yaml").read_text()))
    p["/**"]["ros__parameters"]["granularity"] = "binary"
    p["decoder"]["ros__parameters"].update(decoder="lda", artifact="", train_dataset=str(dataset), train_exclude="001")
    p["fnirs_replay"]["ros__parameters"].update(dataset_dir=str(dataset), rate_factor=float(rate), lsl_stream=stream)
    p["learner"]["ros__parameters"].update({"run_dir": str(work / "run"), "total_steps": 10_000_000,
                                            "eval.every_steps": 10_000_000, "eval.n_episodes": 2,
                                            "feedback.wait_s": 8.0 / rate + 1.0, "log_feedback": True})
    del p["recorder"], p["lsl_player"]
    path = work / "params.yaml"
    path.write_text(yaml.safe_dump(p))
    return path


def wait_for(log: Path, text: str, timeout: float, proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if text in log.read_text(errors="replace"):
            return
        if proc.poll() is not None:
            raise SystemExit(f"{log.name} exited before {text!r}:\n{log.read_text()[-3000:]}")
        time.sleep(0.1)
    raise SystemExit(f"{log.name}: no {text!r} within {timeout} s:\n{log.read_text()[-3000:]}")


def run_rate(rate: float, seconds: float, dataset: Path, root: Path) -> dict:
    work = root / f"rate_{rate:g}"
    work.mkdir()
    env = ros_env(work / "roslog")
    stream = f"bench-lsl-{os.getpid()}-{rate:g}"
    params = params_file(work, dataset, rate, stream)
    procs, logs = {}, {}
    listener = WindowListener(env)
    try:
        for name in ("learner", "decoder", "sim", "fnirs_replay"):
            logs[name] = work / f"{name}.log"
            procs[name] = subprocess.Popen([str(EXE / name), "--ros-args", "--params-file", str(params)], env=env,
                                           stdout=logs[name].open("wb"), stderr=subprocess.STDOUT)
        for name in procs:
            wait_for(logs[name], "ready", 180, procs[name])
        push_log = work / "pushes.csv"
        logs["player"] = work / "player.log"
        procs["player"] = subprocess.Popen(
            [sys.executable, "-m", "neuroloop_nodes.sources.lsl", "play", str(dataset), "--participant", "001",
             "--interaction-task", "passive", "--rate-factor", str(rate), "--stream-name", stream,
             "--wait-for-consumer-s", "120", "--repeat", "0",
             "--push-log", str(push_log)], env={**env, "PYTHONPATH": str(REPO / "neuroloop_nodes")},
            stdout=logs["player"].open("wb"), stderr=subprocess.STDOUT)
        wait_for(logs["fnirs_replay"], "open", 120, procs["fnirs_replay"])
        while not push_log.exists() or not push_log.read_text():
            time.sleep(0.05)
        cpu0 = {n: cpu_seconds(procs[n].pid) for n in ("fnirs_replay", "decoder", "player")}
        t0 = time.monotonic()
        time.sleep(seconds)
        cpu1 = {n: cpu_seconds(procs[n].pid) for n in cpu0}
        wall = time.monotonic() - t0
        procs["player"].send_signal(signal.SIGINT)
        procs["player"].wait(20)
        time.sleep(max(3.0, 8.0 / rate + 2.0))  # the last windows' feedback reaches the learner
    finally:
        for name in ("fnirs_replay", "sim", "decoder", "learner"):
            if name in procs and procs[name].poll() is None:
                procs[name].send_signal(signal.SIGINT)
        for p in procs.values():
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()
        listener.close()
    pushes = np.loadtxt(push_log, delimiter=",", ndmin=2)  # (lsl ts of a burst's last sample, wall time)
    received = {}
    with (work / "run" / "feedback_received.csv").open() as f:
        for row in csv.reader(f):
            received.setdefault(int(row[0]), int(row[1]) * 1e-9)
    rows = sorted(listener.rows)
    lat_pub, lat_end, lat_fb, lat_dec, late = [], [], [], [], 0
    hop_s = 5 / 5.2 / rate
    for idx, end, pub, _, _ in rows:
        b = int(np.searchsorted(pushes[:, 0], end - 1e-6))  # the first burst reaching the window's end
        if b >= len(pushes):
            continue
        push_wall = pushes[b, 1]
        lat_pub.append(pub - push_wall)
        lat_end.append(pub - (push_wall + (end - pushes[b, 0]) / rate))
        late += (pub - push_wall) > hop_s
        if idx in received:
            lat_fb.append(received[idx] - push_wall)
        if idx in listener.decoded:
            lat_dec.append(listener.decoded[idx] - push_wall)
    published = {r[0] for r in rows}
    replay_log = logs["fnirs_replay"].read_text(errors="replace")
    summary = next((ln.split("LSL: ", 1)[1] for ln in replay_log.splitlines() if "LSL: " in ln), "")
    return {
        "rate": rate, "streamed_s": round(wall, 1), "windows_published": len(published),
        "windows_tagged_with_online_step": sum(1 for r in rows if r[3] >= 0),
        "windows_with_feedback_in_learner": len(published & set(received)),
        "dropped": len(published - set(received)), "late": int(late), "late_threshold_ms": round(hop_s * 1e3, 1),
        "sample_to_window_published": percentiles(lat_pub),
        "window_end_to_published": percentiles(lat_end),
        "sample_to_feedback_published": percentiles(lat_dec),
        "sample_to_feedback_in_learner": percentiles(lat_fb),
        "feedback_over_100ms": int(np.sum(np.asarray(lat_fb) > 0.1)),
        "cpu_core_fraction": {n: round((cpu1[n] - cpu0[n]) / wall, 3) for n in cpu0},
        "fnirs_replay_summary": summary.strip(),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=40.0, help="wall seconds of streaming per rate")
    ap.add_argument("--rates", type=float, nargs="+", default=[1.0, 10.0])
    ap.add_argument("--json", help="write the figures (and the CPU model) to this file")
    ap.add_argument("--no-netns", action="store_true", help="do not enter a private network namespace")
    a = ap.parse_args()
    if not os.environ.get("NL_BENCH_READY"):  # once: the ROS environment, and a private network namespace
        env = {**ros_env(Path(tempfile.gettempdir()) / "bench_lsl_roslog"), "NL_BENCH_READY": "1"}
        cmd = [sys.executable, *sys.argv]
        if not a.no_netns and os.geteuid() == 0 and shutil.which("unshare"):
            cmd = ["unshare", "--net", "sh", "-c", 'ip link set lo up && exec "$0" "$@"', *cmd]
            env["NL_BENCH_IN_NETNS"] = "1"
        return subprocess.call(cmd, env=env)
    from neuroloop_nodes.data.synthetic import SyntheticConfig, generate_dataset

    out = {"benchmark": "bench_lsl", "cpu_model": cpu_model(), "cpus": os.cpu_count(),
           "private_network_namespace": bool(os.environ.get("NL_BENCH_IN_NETNS")),
           "command": " ".join(["benchmarks/bench_lsl.py", *sys.argv[1:]]),
           "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "results": []}
    with tempfile.TemporaryDirectory(prefix="bench_lsl_") as tmp:
        root = Path(tmp)
        dataset = root / "dataset"
        generate_dataset(dataset, SyntheticConfig.small(seed=5))
        for rate in a.rates:
            r = run_rate(rate, a.seconds, dataset, root)
            out["results"].append(r)
            print(json.dumps(r, indent=1), flush=True)
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps(out, indent=1) + "\n")
        print(f"wrote {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
