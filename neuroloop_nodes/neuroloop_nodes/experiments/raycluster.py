"""A Ray cluster of separate processes on this machine, started the way ``ray start`` starts one on
several machines: a head node and worker nodes, every socket on 127.0.0.1.

For testing the sweep runner against a real multi-node cluster (node loss included) and for
measuring it, without a second machine:

    python -m neuroloop_nodes.experiments.raycluster up --workers 1     # prints the address
    ./nl sweep run --preset small --ray 127.0.0.1:6390
    python -m neuroloop_nodes.experiments.raycluster down

On real machines run the same ``ray start`` commands by hand (``--node-ip-address`` set to each
machine's own address on the cluster network); this module only keeps them on loopback and
tracks the processes so that ``down`` and ``kill_worker`` touch this cluster and no other Ray.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STATE = Path(tempfile.gettempdir()) / "neuroloop_raycluster.json"


def _ray_cli() -> str:
    here = Path(sys.executable).with_name("ray")
    exe = str(here) if here.exists() else shutil.which("ray")
    if not exe:
        raise RuntimeError("the `ray` command is missing: scripts/setup.sh installs it (requirements.txt)")
    return exe


def _pids_with(text: str) -> list[int]:
    """Processes whose command line holds ``text``, and their descendants."""
    # /proc, not `ps -o args`: ps cuts a command line to $COLUMNS (80 under pytest-xdist, and
    # without a terminal), which hid the raylet's --temp-dir and with it the whole cluster
    procs = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            ppid = _ppid(int(d.name))
            if ppid is not None:
                procs[int(d.name)] = (ppid, _cmdline(int(d.name)))
    chosen = {pid for pid, (_, args) in procs.items() if text in args and pid != os.getpid()}
    grew = True
    while grew:
        kids = {pid for pid, (ppid, _) in procs.items() if ppid in chosen and pid not in chosen}
        chosen |= kids
        grew = bool(kids)
    return sorted(chosen)


class LocalCluster:
    """Head + ``n_workers`` worker nodes, ``cpus_per_node`` CPUs each, in a private temp dir."""

    def __init__(self, n_workers: int = 1, cpus_per_node: int = 1, port: int = 6390, env: dict | None = None,
                 temp_dir: str | None = None) -> None:
        self.n_workers, self.cpus, self.port = n_workers, cpus_per_node, port
        self.temp_dir = temp_dir or tempfile.mkdtemp(prefix="nlray_")
        # a lost node is noticed in about 2 s instead of Ray's default 30 s (health checks every 0.5 s)
        self.env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0", OMP_NUM_THREADS="1",
                        RAY_health_check_period_ms="500", RAY_health_check_failure_threshold="3",
                        RAY_health_check_timeout_ms="1000", **(env or {}))
        self.worker_ports = [port + 1 + i for i in range(n_workers)]

    @property
    def address(self) -> str:
        return f"127.0.0.1:{self.port}"

    def _ray(self, *args: str) -> None:
        p = subprocess.run([_ray_cli(), "start", *args, "--node-ip-address=127.0.0.1", f"--num-cpus={self.cpus}",
                            "--disable-usage-stats"], env=self.env, capture_output=True, text=True, timeout=120)
        if p.returncode != 0:
            self.stop()
            raise RuntimeError(f"`ray start {' '.join(args)}` failed ({p.returncode}):\n{p.stdout[-2000:]}{p.stderr[-2000:]}")

    def start(self) -> str:
        # Ray 2.61 turns token authentication on by default and `ray start` refuses to make the token;
        # a throwaway cluster on one machine makes it as a bare ray.init() does (~/.ray/auth_token,
        # kept if there is one), and every node and driver here reads it from there.
        p = subprocess.run([_ray_cli(), "get-auth-token", "--generate"], env=self.env, stdout=subprocess.DEVNULL,
                           stderr=subprocess.PIPE, text=True, timeout=60)
        if p.returncode != 0:
            raise RuntimeError(f"`ray get-auth-token --generate` failed ({p.returncode}): {p.stderr[-2000:]}")
        self._ray("--head", f"--port={self.port}", "--include-dashboard=false", f"--temp-dir={self.temp_dir}")
        for wp in self.worker_ports:
            self._ray(f"--address={self.address}", f"--node-manager-port={wp}")
        return self.address

    def wait_for_nodes(self, timeout: float = 60.0) -> int:
        """Block until head + workers are alive in the cluster; returns how many are."""
        # Ray is optional: only the Ray runner needs it
        import ray

        deadline = time.time() + timeout
        fresh = not ray.is_initialized()
        if fresh:
            ray.init(address=self.address, log_to_driver=False)
        try:
            while True:
                alive = sum(1 for n in ray.nodes() if n.get("Alive"))
                if alive >= 1 + self.n_workers or time.time() > deadline:
                    return alive
                time.sleep(0.5)
        finally:
            if fresh:
                ray.shutdown()

    def raylet_pid(self, worker: int) -> int | None:
        mark = f"--node_manager_port={self.worker_ports[worker]}"
        pids = [p for p in _pids_with(self.temp_dir) if mark in _cmdline(p) and "raylet" in _cmdline(p)]
        return pids[0] if pids else None

    def node_pids(self, worker: int) -> list[int]:
        """The worker node's raylet and every process it started (its task workers, agents)."""
        raylet = self.raylet_pid(worker)
        if raylet is None:
            return []
        return [raylet] + [p for p in _pids_with(self.temp_dir) if _is_descendant(p, raylet)]

    def kill_worker(self, worker: int = 0) -> list[int]:
        """SIGKILL a worker node (its raylet and the processes under it), as when a machine is lost."""
        pids = self.node_pids(worker)
        for p in pids:
            try:
                os.kill(p, signal.SIGKILL)
            except ProcessLookupError:
                pass
        return pids

    def stop(self) -> None:
        """End this cluster's processes only (never `ray stop`, which ends every Ray on the machine)."""
        for sig in (signal.SIGTERM, signal.SIGKILL):
            pids = _pids_with(self.temp_dir)
            for p in pids:
                try:
                    os.kill(p, sig)
                except ProcessLookupError:
                    pass
            if not pids:
                break
            time.sleep(1.0)
        shutil.rmtree(self.temp_dir, ignore_errors=True)

    def __enter__(self) -> "LocalCluster":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def _ppid(pid: int) -> int | None:
    try:
        return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return None


def _is_descendant(pid: int, ancestor: int) -> bool:
    while pid > 1:
        pid = _ppid(pid)
        if pid is None:
            return False
        if pid == ancestor:
            return True
    return False


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    up = sub.add_parser("up", help="start a head and worker nodes on 127.0.0.1")
    up.add_argument("--workers", type=int, default=1)
    up.add_argument("--cpus-per-node", type=int, default=1)
    up.add_argument("--port", type=int, default=6390)
    sub.add_parser("down", help="stop the cluster `up` started")
    a = ap.parse_args(argv)
    if a.cmd == "up":
        c = LocalCluster(a.workers, a.cpus_per_node, a.port)
        c.start()
        STATE.write_text(json.dumps({"temp_dir": c.temp_dir, "address": c.address}))
        print(c.address)
        return 0
    if not STATE.exists():
        print(f"no cluster recorded in {STATE}", file=sys.stderr)
        return 1
    st = json.loads(STATE.read_text())
    LocalCluster(temp_dir=st["temp_dir"]).stop()
    STATE.unlink()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
