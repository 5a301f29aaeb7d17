"""`neuroloop` / `./nl`: the pip-only stand-in for `ros2 run`, `ros2 launch`, `ros2 bag`, `ros2 topic`, `ros2 node`.

There is no `ros2` CLI on PyPI, so this resolves executables exactly as
`ros2 run` does (ament index -> <prefix>/lib/<package>/<executable>) and
starts the graph from the same description `loop.launch.py` uses.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import yaml

from neuroloop_nodes.configbase import ConfigError, add_config_options, config_from_options, given_values
from neuroloop_nodes.loopback import use_loopback_dds
from neuroloop_nodes.recording.player_config import BagPlayerConfig
from neuroloop_nodes.tools.graph import GraphError, load_graph
from neuroloop_nodes.tools.progress import Progress

FIX = "run scripts/setup.sh, then source ros2_ws/install/setup.bash (./nl does both)"


def _ament():
    try:
        # the ament index only inside a built ROS workspace
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix, get_package_share_directory
    except ImportError:
        sys.exit(f"error: ament_index_python is not importable: the ROS environment is not set up; {FIX}")
    if not os.environ.get("AMENT_PREFIX_PATH"):  # the index raises a bare OSError about it otherwise
        sys.exit(f"error: AMENT_PREFIX_PATH is not set: the ROS workspace is not sourced; {FIX}")
    return PackageNotFoundError, get_package_prefix, get_package_share_directory


def resolve_executable(package: str, executable: str) -> Path:
    """<prefix of package>/lib/<package>/<executable>, as `ros2 run` looks it up."""
    not_found, get_prefix, _ = _ament()
    try:
        prefix = Path(get_prefix(package))
    except not_found:
        raise SystemExit(f"error: package '{package}' not found in the ament index (AMENT_PREFIX_PATH); {FIX}") from None
    exe = prefix / "lib" / package / executable
    if not (exe.is_file() and os.access(exe, os.X_OK)):
        found = sorted(p.name for p in (prefix / "lib" / package).glob("*") if os.access(p, os.X_OK))
        raise SystemExit(
            f"error: no executable '{executable}' in package '{package}' (looked in {exe.parent}); "
            f"found: {', '.join(found) or 'none'}; if you just added it, {FIX}"
        )
    return exe


def share_of(package: str) -> Path:
    not_found, _, get_share = _ament()
    try:
        return Path(get_share(package))
    except not_found:
        raise SystemExit(f"error: package '{package}' not found in the ament index; {FIX}") from None


def cmd_run(ns: argparse.Namespace) -> int:
    exe = resolve_executable(ns.package, ns.executable)
    use_loopback_dds()
    os.execv(str(exe), [str(exe), *ns.args])
    return 0  # not reached


def _cpu_seconds(pid: int) -> float | None:
    """A live process's user + system CPU seconds (/proc/<pid>/stat), None once it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _cpu_line(cpu: dict[str, float], wall_s: float) -> str:
    """Where a graph's two cores went: each node's CPU seconds and its share of the wall time."""
    parts = ", ".join(f"{n} {c:.1f} s ({c / max(wall_s, 1e-9):.0%})" for n, c in sorted(cpu.items(), key=lambda x: -x[1]))
    return f"[launch] CPU per node over {wall_s:.1f} s of wall time: {parts}; {sum(cpu.values()):.1f} s in all"


def _cpu_report(cpu: dict[str, float], wall_s: float,
                online: tuple[float, dict[str, float]] | None = None) -> dict:
    """cpu.json: each node's CPU seconds and the cores they kept busy, over the run and (``online``: the
    wall seconds from the learner's first online status and each node's CPU seconds by then) over the part
    of the loop the sim and the learner share (waiting for the demonstrations leaves the sim idle)."""
    report = {"wall_s": round(wall_s, 1), "cpu_s": {n: round(c, 1) for n, c in cpu.items()},
              "cores_busy": round(sum(cpu.values()) / max(wall_s, 1e-9), 3)}
    if online is not None:
        wall, before = online
        used = {n: round(c - before.get(n, 0.0), 1) for n, c in cpu.items()}
        report["online"] = {"wall_s": round(wall, 1), "cpu_s": used,
                            "cores_busy": round(sum(used.values()) / max(wall, 1e-9), 3)}
    return report


def _pump(name: str, stream, out) -> None:
    for line in iter(stream.readline, b""):
        out.write(f"[{name}] {line.decode(errors='replace')}")
        out.flush()


# With --log-dir, a node's line reaches the console only if it matters to a person watching.
IMPORTANT = re.compile(r"\[(WARN|ERROR|FATAL)\]|Traceback|Error|eval at \d+ env steps|injected \d+ demonstrations|done: ")


class _Console:
    """Lines above one status line that is redrawn in place (a terminal) or printed now and then (a pipe)."""

    def __init__(self, out, tty: bool) -> None:
        self.out, self.tty, self.status, self.lock = out, tty, "", threading.Lock()

    def print(self, text: str) -> None:
        with self.lock:
            if self.tty and self.status:
                self.out.write("\r\033[K")
            self.out.write(text.rstrip("\n") + "\n")
            if self.tty and self.status:
                self.out.write(self.status)
            self.out.flush()

    def set_status(self, line: str) -> None:
        with self.lock:
            self.status = line
            self.out.write(("\r\033[K" + line) if self.tty else line + "\n")
            self.out.flush()

    def end(self) -> None:
        with self.lock:
            if self.tty and self.status:
                self.out.write("\n")
                self.out.flush()
            self.status = ""


def _pump_to_log(name: str, stream, log, console: _Console) -> None:
    for raw in iter(stream.readline, b""):
        line = raw.decode(errors="replace")
        log.write(line)
        log.flush()
        if IMPORTANT.search(line):
            console.print(f"[{name}] {line}")


def _total_steps(params_file: str | None) -> int:
    """The learner's total_steps in a parameters file (0 when it gives none)."""

    try:
        doc = yaml.safe_load(Path(params_file).read_text()) if params_file else {}
        return int(doc["learner"]["ros__parameters"].get("total_steps", 0))
    except (OSError, KeyError, TypeError, ValueError, AttributeError, yaml.YAMLError):
        return 0


def _die_with_launcher():
    """The launched node's parent-death signal (Linux): SIGTERM when the launcher dies, even by SIGKILL,
    since each node runs in a session of its own and no signal to the launcher's group reaches it."""
    import ctypes  # in-function: only the launcher's children need it, and only on Linux

    libc = ctypes.CDLL(None, use_errno=True)
    PR_SET_PDEATHSIG = 1

    def arm() -> None:  # runs in the child between fork and exec: a libc call only
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)

    return arm if sys.platform.startswith("linux") else None


def cmd_launch(ns: argparse.Namespace) -> int:

    overrides = {}
    for a in ns.arguments:
        if ":=" not in a:
            raise SystemExit(f"error: launch argument {a!r} must look like name:=value")
        k, v = a.split(":=", 1)
        overrides[k] = v
    graph = Path(ns.graph)
    if not graph.is_file():
        name = ns.graph if ns.graph.endswith(".yaml") else f"{ns.graph}.graph.yaml"
        graph = share_of(ns.package) / "launch" / name
    try:
        _, nodes = load_graph(graph, overrides, share_of)
    except GraphError as exc:
        raise SystemExit(f"error: {exc}") from None
    use_loopback_dds()
    env = dict(os.environ)
    procs: list[tuple[str, subprocess.Popen, bool]] = []
    stopping = False

    def stop(*_):
        nonlocal stopping
        stopping = True

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    log_dir = Path(ns.log_dir) if ns.log_dir else None
    console = _Console(sys.stdout, sys.stdout.isatty())
    say = console.print if log_dir else (lambda text: print(text, flush=True))
    logs = []
    if log_dir:
        log_dir.mkdir(parents=True, exist_ok=True)
        say(f"[launch] full node logs in {log_dir}/<node>.log; one status line below")
    arm = _die_with_launcher()
    for spec in nodes:
        if spec.delay_s:
            time.sleep(spec.delay_s)
        exe = resolve_executable(spec.package, spec.executable)
        p = subprocess.Popen([str(exe), *spec.ros_args()], env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, start_new_session=True, preexec_fn=arm)
        if log_dir:
            logs.append((log_dir / f"{spec.label}.log").open("a"))
            threading.Thread(target=_pump_to_log, args=(spec.label, p.stdout, logs[-1], console), daemon=True).start()
        else:
            threading.Thread(target=_pump, args=(spec.label, p.stdout, sys.stdout), daemon=True).start()
        procs.append((spec.label, p, spec.required))
        say(f"[launch] started {spec.label} ({spec.package}/{spec.executable}) pid {p.pid}")
    progress = None
    if log_dir:
        try:
            progress = Progress(_total_steps(overrides.get("params_file"))).start()
        except Exception as exc:  # noqa: BLE001 - no status line is no reason to stop a run
            say(f"[launch] no status line ({exc})")
    period = 0.5 if console.tty else ns.status_period_s
    next_status = time.monotonic()
    code = 0
    cpu: dict[str, float] = {}  # each node's last CPU seconds seen (a node that exits keeps its last)
    online: tuple[float, dict[str, float]] | None = None  # when the learner first said online, and the CPU by then
    started = time.monotonic()
    while not stopping:
        for name, p, required in procs:
            if (c := _cpu_seconds(p.pid)) is not None and p.returncode is None:
                cpu[name] = c
            rc = p.poll()
            if rc is not None and required:
                say(f"[launch] required node {name} exited with {rc}; stopping the graph")
                code = rc
                stopping = True
        if online is None and progress is not None and (progress.status or {}).get("phase") == 1:
            online = (time.monotonic(), dict(cpu))
        if all(p.poll() is not None for _, p, _ in procs):
            break
        if progress is not None and time.monotonic() >= next_status:
            console.set_status(progress.line())
            next_status = time.monotonic() + period
        time.sleep(0.1)
    ran_s = time.monotonic() - started
    if progress is not None:
        console.set_status(progress.line())
        console.end()
        progress.stop()
    # Stop in reverse start order (producers before consumers, the recorder last), each in
    # turn, so what is in flight is still decoded, learned from and recorded.
    deadline = time.monotonic() + ns.grace_s
    for name, p, _ in reversed(procs):
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
        try:
            p.wait(timeout=max(0.5, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            print(f"[launch] {name} did not stop on SIGINT; sending SIGTERM", flush=True)
            p.terminate()
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
    if cpu:
        print(_cpu_line(cpu, ran_s), flush=True)
        report = _cpu_report(cpu, ran_s, None if online is None else (started + ran_s - online[0], online[1]))
        if "online" in report:
            print(f"[launch] from the first online episode: {report['online']['cores_busy']:.2f} cores busy over "
                  f"{report['online']['wall_s']:.1f} s", flush=True)
        if log_dir:
            (log_dir / "cpu.json").write_text(json.dumps(report, indent=1))
    bad = [(n, p.returncode) for n, p, _ in procs if p.returncode not in (0, None)]
    for n, rc in bad:
        print(f"[launch] {n} exited with {rc}" + (f" (log: {log_dir / (n + '.log')})" if log_dir else ""), flush=True)
    for fh in logs:
        fh.close()
    return code or (1 if bad else 0)


def cmd_doctor(ns: argparse.Namespace) -> int:
    """Start two probe processes and exchange every neuroloop_msgs type over DDS; with --lsl, list
    the LSL streams visible with NeuroLoop's loopback configuration and check them against the
    decoder's feature spec instead."""

    if ns.lsl:
        # lazy: sources.lsl loads pandas and numpy; importing this module does not
        from neuroloop_nodes.sources.lsl import list_streams

        return list_streams(ns.decoder, ns.wait)

    exe = resolve_executable("neuroloop_nodes", "interface_probe")
    use_loopback_dds()
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "report.json"
        listener = subprocess.Popen([str(exe), "--ros-args", "-p", "role:=listener", "-p", f"report:={report}"], env=env)
        talker = subprocess.Popen([str(exe), "--ros-args", "-p", "role:=talker"], env=env)
        rc = talker.wait(60), listener.wait(60)
    ok = rc == (0, 0)
    print("doctor: every neuroloop_msgs type crossed DDS intact" if ok else f"doctor: FAILED (exit codes {rc})")
    return 0 if ok else 1


def cmd_bag_info(ns: argparse.Namespace) -> int:
    """Like `ros2 bag info`: what a bag holds, read from the MCAP itself (cut-off bags too)."""
    # lazy: recording.bag loads mcap; importing this module does not
    from neuroloop_nodes.recording.bag import BagError
    # lazy: recording.reader loads mcap; importing this module does not
    from neuroloop_nodes.recording.reader import BagReader

    try:
        reader = BagReader(ns.bag)
        scan = reader.scan()
    except (BagError, OSError) as exc:
        raise SystemExit(f"error: {exc}") from None
    first = scan.first_ns or 0
    duration = (scan.last_ns - first) / 1e9 if scan.first_ns is not None else 0.0
    state = "complete" if scan.complete else f"NOT FINISHED ({scan.error}); run: ./nl bag recover {ns.bag}"
    print(f"Files:             {reader.mcap_path} ({scan.file_bytes / 1e6:.2f} MB)")
    print(f"State:             {state}")
    print(f"Storage id:        mcap ({scan.chunks} chunks)")
    print(f"Duration:          {duration:.3f} s")
    print(f"Start:             {time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime(first / 1e9))}.{first % 10**9:09d} UTC")
    print(f"Messages:          {scan.message_count}")
    print("Topic information:")
    for t in scan.topics.values():
        q = ", ".join(f"{p.reliability}/{p.durability}" for p in t.offered_qos_profiles) or "unknown"
        print(f"  Topic: {t.name} | Type: {t.type} | Count: {t.message_count} | "
              f"Serialization Format: {t.serialization_format} | QoS: {q}")
    if reader.info is not None and reader.info.message_count != scan.message_count:
        said, held = reader.info.message_count, scan.message_count
        if said < held:
            why = ("it lags the file: the writer rewrites it about once a second, and had not since its last chunk"
                   if not scan.complete else "it lags the file")
        else:
            why = (f"MORE than the file holds ({said - held} messages missing from the file: it was cut after "
                   f"the metadata was written, e.g. a truncated copy; `./nl bag recover` refuses to drop them "
                   f"unless given --accept-loss)")
        print(f"note: metadata.yaml says {said} messages, the file holds {held}: {why}")
    return 0


def cmd_bag_play(ns: argparse.Namespace) -> int:
    """Like `ros2 bag play`: runs the bag_player node; the options given are its parameters, checked
    here (BagPlayerConfig) before the node starts."""
    try:
        config_from_options(ns, BagPlayerConfig, "bag play")
    except ConfigError as exc:
        raise SystemExit(f"error: {exc}") from None
    exe = resolve_executable("neuroloop_nodes", "bag_player")
    args = [str(exe), "--ros-args"]
    for name, value in given_values(ns, BagPlayerConfig).items():
        args += ["-p", f"{name}:={str(value).lower() if isinstance(value, bool) else value}"]
    use_loopback_dds()
    os.execv(str(exe), args)
    return 0  # not reached


def cmd_bag_recover(ns: argparse.Namespace) -> int:
    """Completes a bag whose writer died (kill -9, power loss): summary, indexes, footer, metadata.yaml."""
    # lazy: recording.bag loads mcap; importing this module does not
    from neuroloop_nodes.recording.bag import BagError
    # lazy: recording.recover loads mcap; importing this module does not
    from neuroloop_nodes.recording.recover import recover

    try:
        report = recover(ns.bag, force=ns.force, keep_original=not ns.no_backup, accept_loss=ns.accept_loss)
    except (BagError, OSError) as exc:
        raise SystemExit(f"error: {exc}") from None
    print(report)
    return 0


def add_bag_commands(sub) -> None:
    b = sub.add_parser("bag", help="like `ros2 bag`: info, play, recover MCAP bags (rosbag2 layout)")
    bs = b.add_subparsers(dest="bag_command", required=True)
    i = bs.add_parser("info", help="topics, counts, QoS and state of a bag")
    i.add_argument("bag", help="bag directory (or its .mcap file)")
    i.set_defaults(func=cmd_bag_info)
    p = bs.add_parser("play", help="replay a bag's messages (raw CDR) on their topics")
    p.add_argument("bag", help="bag directory (or its .mcap file)")
    add_config_options(p, BagPlayerConfig, "playback (the bag_player node's parameters)", skip=("bag",))
    p.set_defaults(func=cmd_bag_play)
    rc = bs.add_parser("recover", help="make a cut-off bag (writer crashed) complete again")
    rc.add_argument("bag")
    rc.add_argument("--force", action="store_true", help="rewrite even a complete bag")
    rc.add_argument("--keep-original", action="store_true",
                    help="(the default now) keep the old .mcap and metadata.yaml as *.orig before rewriting")
    rc.add_argument("--no-backup", action="store_true", help="do not keep *.orig copies of what is rewritten")
    rc.add_argument("--accept-loss", action="store_true",
                    help="rewrite even when the file holds fewer messages than metadata.yaml counts")
    rc.set_defaults(func=cmd_bag_recover)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="neuroloop", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="like `ros2 run PACKAGE EXECUTABLE [args] [--ros-args ...]`")
    r.add_argument("package")
    r.add_argument("executable")
    r.add_argument("args", nargs=argparse.REMAINDER)
    r.set_defaults(func=cmd_run)
    la = sub.add_parser("launch", help="like `ros2 launch PACKAGE GRAPH [name:=value ...]`")
    la.add_argument("package")
    la.add_argument("graph", help="graph name (loop), file name (loop.graph.yaml) or a path")
    la.add_argument("arguments", nargs="*", help="launch arguments name:=value")
    la.add_argument("--grace-s", type=float, default=15.0, help="seconds nodes get to stop on SIGINT")
    la.add_argument("--log-dir", help="each node's output to DIR/<node>.log; the console shows warnings, "
                                      "milestones and one live status line of the loop")
    la.add_argument("--status-period-s", type=float, default=10.0,
                    help="--log-dir, output not a terminal: print the status line this often")
    la.set_defaults(func=cmd_launch)
    d = sub.add_parser("doctor", help="exchange every message type between two processes (--lsl: the LSL streams)")
    d.add_argument("--lsl", action="store_true", help="list the LSL streams visible here (loopback config), their "
                                                      "type, channels and rate, and whether they match the decoder")
    d.add_argument("--decoder", help="--lsl: check against this decoder artifact's feature spec (default: ours)")
    d.add_argument("--wait", type=float, default=2.0, help="--lsl: seconds to listen for streams")
    d.set_defaults(func=cmd_doctor)
    add_bag_commands(sub)
    # lazy: tools.introspect loads numpy; importing this module does not
    from neuroloop_nodes.tools.introspect import add_commands as add_introspection_commands

    add_introspection_commands(sub)
    ns = ap.parse_args(argv)
    try:
        return ns.func(ns)
    except SystemExit as exc:  # "error: ..." raised for bad input: one line, exit 2 (argparse's code)
        if isinstance(exc.code, str):
            print(exc.code, file=sys.stderr)
            return 2
        raise
    except KeyboardInterrupt:
        print("stopped (Ctrl-C)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
