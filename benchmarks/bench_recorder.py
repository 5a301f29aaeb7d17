"""Recording throughput: the bag writer alone, and the recorder node over DDS.

    .venv/bin/python benchmarks/bench_recorder.py [--count 2000]

Part 1 writes synthetic CDR payloads with BagWriter (no ROS). Part 2 starts
the installed recorder and a publisher of every neuroloop_msgs type (as fast
as reliable QoS lets it) as separate processes on loopback, and reports how
many messages the bag holds and at what rate they arrived.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "neuroloop_nodes"))

from neuroloop_nodes.recording.bag import BagWriter  # noqa: E402
from neuroloop_nodes.recording.reader import BagReader  # noqa: E402
from neuroloop_nodes.recording.metadata import read_metadata  # noqa: E402
from neuroloop_nodes.recording.msgdefs import MessageDefinitions  # noqa: E402


def bench_writer(tmp: Path) -> None:
    defs = MessageDefinitions([REPO / ".venv"])
    for size, n in ((1_000, 20_000), (100_000, 500)):
        for comp in ("zstd", "none"):
            payload = b"\x00\x01\x00\x00" + os.urandom(size // 2) + bytes(size // 2)
            w = BagWriter(tmp / f"w_{size}_{comp}", definitions=defs, compression=comp)
            w.add_topic("/x", "std_msgs/msg/String")
            t0 = time.perf_counter()
            for i in range(n):
                w.write("/x", payload, i)
            w.close()
            dt = time.perf_counter() - t0
            mb = n * len(payload) / 1e6
            print(f"writer  {size:>7} B x {n:>6}  {comp:<5}: {n / dt:9.0f} msg/s  {mb / dt:7.1f} MB/s  "
                  f"file {w.bytes_written / 1e6:6.1f} MB, {w.chunks_written} chunks")


def ros_env() -> dict[str, str]:
    out = subprocess.run(["bash", "-c", f"set +u; source {REPO}/ros2_ws/install/setup.bash && env -0"],
                         capture_output=True, check=True).stdout
    env = dict(item.split("=", 1) for item in out.decode().split("\0") if "=" in item)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID="97", PYTHONUNBUFFERED="1")
    return env


def bench_graph(tmp: Path, count: int) -> None:
    env = ros_env()
    env["ROS_LOG_DIR"] = str(tmp / "log")
    bag = tmp / "graph"
    exe = REPO / "ros2_ws/install/neuroloop_nodes/lib/neuroloop_nodes/recorder"
    rec = subprocess.Popen([str(exe), "--ros-args", "-p", f"output_dir:={bag}", "-p", "regex:=^/bench/"],
                           env=env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    pub = subprocess.Popen([str(REPO / ".venv/bin/python"), str(REPO / "tests/recording/ros_helpers.py"), "publish",
                            "--prefix", "/bench", "--count", str(count)], env=env, stdout=subprocess.PIPE, text=True)
    assert pub.stdout.readline().strip() == "matched"
    t0 = time.monotonic()
    reliable = ["/bench/FnirsWindow", "/bench/NeuralFeedback", "/bench/Episode"]  # keep-last 1000, reliable
    expected = len(reliable) * count
    deadline = t0 + 60
    while time.monotonic() < deadline:
        try:
            if sum(read_metadata(bag).topic(t).message_count for t in reliable) >= expected:
                break
        except (OSError, KeyError):
            pass
        time.sleep(0.01)
    wall = time.monotonic() - t0
    pub_out = pub.communicate()[0]
    rec.send_signal(signal.SIGINT)
    rec.wait(30)
    reader = BagReader(bag)
    msgs = list(reader.messages())
    counts = {t: i.message_count for t, i in reader.topics.items()}
    got = sum(counts[t] for t in reliable)
    mb = sum(len(m.data) for m in msgs) / 1e6
    lat = sorted((m.log_time_ns - m.publish_time_ns) / 1e6 for m in msgs)
    print(f"graph   publisher -> recorder, {count} of each type as fast as possible: {got}/{expected} reliable "
          f"messages on disk {wall:.2f} s after the publisher started = {got / wall:.0f} msg/s; all topics "
          f"{len(msgs)} messages ({mb:.1f} MB) {counts}; DDS publish->receive p50 {lat[len(lat) // 2]:.2f} ms, "
          f"p99 {lat[int(len(lat) * 0.99)]:.2f} ms; publisher: {pub_out.strip().splitlines()[-1]}")
    print("        (PolicyWeights/LearnerStatus are keep-last 1 and chatter best-effort: their losses at full "
          "speed are the QoS, not the recorder)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--count", type=int, default=2000, help="messages of each of the 6 types (graph part)")
    ns = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        bench_writer(Path(tmp))
        bench_graph(Path(tmp), ns.count)


if __name__ == "__main__":
    main()
