"""Fixtures for tests that start real ROS 2 node processes.

The ROS environment is taken from ros2_ws/install/setup.bash (built by
scripts/setup.sh), so these tests work from `./nl test` and from a bare
`pytest` alike. Every test gets its own ROS_DOMAIN_ID; traffic stays on
loopback.
"""

from __future__ import annotations

import itertools
import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
INSTALL = REPO / "ros2_ws" / "install"


def _domain_block() -> tuple[int, int]:
    """(first, width): the ROS_DOMAIN_IDs this test process may use. Under pytest-xdist each worker
    gets its own block of 1..100, so two workers' graphs never discover each other; inside it the
    start depends on the pid, so two pytest runs at once are unlikely to meet either."""
    n = max(1, int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")))
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    i = int(worker[2:]) if worker[2:].isdigit() else 0
    width = 100 // n
    return 1 + (i % n) * width, width


_first, _width = _domain_block()
_domains = itertools.count(os.getpid() % _width)


def next_domain() -> str:
    """A ROS_DOMAIN_ID of this process's block not handed out before (wrapping after ``_width``)."""
    return str(_first + next(_domains) % _width)


@pytest.fixture(scope="session")
def ros_env_base() -> dict[str, str]:
    setup = INSTALL / "setup.bash"
    if not setup.is_file():
        pytest.fail("ros2_ws is not built: run scripts/setup.sh (./nl test does it)")
    out = subprocess.run(["bash", "-c", f"set +u; source {setup} && env -0"], capture_output=True, check=True).stdout
    env = dict(item.split("=", 1) for item in out.decode().split("\0") if "=" in item)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_PYTHON_CHECK_FIELDS"] = "1"
    env["PYTHONUNBUFFERED"] = "1"
    env["RCUTILS_LOGGING_BUFFERED_STREAM"] = "0"
    return env


@pytest.fixture
def ros_env(ros_env_base, tmp_path) -> dict[str, str]:
    env = dict(ros_env_base)
    env["ROS_DOMAIN_ID"] = next_domain()
    env["ROS_LOG_DIR"] = str(tmp_path / "roslog")
    return env


def executable(name: str) -> Path:
    return INSTALL / "neuroloop_nodes" / "lib" / "neuroloop_nodes" / name


class NodeProcess:
    """A node started from its installed executable, output captured to a file."""

    def __init__(self, name: str, args: list[str], env: dict[str, str], log_dir: Path, cmd: list[str] | None = None):
        self.name = name
        self.log = log_dir / f"{name}-{time.monotonic_ns()}.log"
        self._fh = self.log.open("wb")
        self.proc = subprocess.Popen(cmd or [str(executable(name)), *args], env=env,
                                     stdout=self._fh, stderr=subprocess.STDOUT, cwd=REPO)

    def output(self) -> str:
        self._fh.flush()
        return self.log.read_text(errors="replace")

    def wait_for(self, pattern: str, timeout: float = 30.0) -> re.Match:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            m = re.search(pattern, self.output())
            if m:
                return m
            if self.proc.poll() is not None:
                m = re.search(pattern, self.output())
                if m:
                    return m
                raise AssertionError(f"{self.name} exited ({self.proc.returncode}) before {pattern!r}:\n{self.output()}")
            time.sleep(0.05)
        raise AssertionError(f"{self.name}: no {pattern!r} within {timeout} s:\n{self.output()}")

    def stop(self, sig=signal.SIGINT, timeout: float = 20.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError(f"{self.name} did not exit within {timeout} s of {sig!r}:\n{self.output()}")

    def wait(self, timeout: float = 60.0) -> int:
        return self.proc.wait(timeout)

    def kill_tree(self) -> None:
        """Kill the process and what it started (a launcher's nodes run in sessions of their own, so a
        killed launcher would leave them running): a failed test leaves no node behind."""
        for pid in [*_descendants(self.proc.pid), self.proc.pid]:
            try:
                os.kill(pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        if self.proc.poll() is None:
            self.proc.wait()


def _descendants(pid: int) -> list[int]:
    """Every live descendant of ``pid``, children after their own descendants (from /proc)."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    out: list[int] = []

    def walk(p: int) -> None:
        for c in children.get(p, []):
            walk(c)
            out.append(c)

    walk(pid)
    return out


@pytest.fixture
def start_node(ros_env, tmp_path):
    started: list[NodeProcess] = []

    def _start(name: str, *args: str, env: dict | None = None, cmd: list[str] | None = None) -> NodeProcess:
        p = NodeProcess(name, list(args), env or ros_env, tmp_path, cmd=cmd)
        started.append(p)
        return p

    yield _start
    for p in started:
        p.kill_tree()


def start_recorder(start_node, out, *params: str):
    """A recorder writing to ``out`` that notices new topics fast (params: more -p NAME:=VALUE pairs), once ready."""
    extra = [x for p in params for x in ("-p", p)]
    rec = start_node("recorder", "--ros-args", "-p", f"output_dir:={out}", *extra,
                     "-p", "discovery_period_s:=0.1", "-p", "flush_interval_s:=0.2")
    rec.wait_for(r"ready", 30)
    return rec


@pytest.fixture(scope="session")
def loop_assets(small_dataset, tmp_path_factory) -> dict[str, Path]:
    """The small SYNTHETIC dataset, a ternary decoder trained without participant 001 and a
    ternary per-participant bundle (calibrated), as ./nl up makes by default."""
    from neuroloop_nodes.decoders.training import train_decoder_without, train_per_participant

    from ..conftest import made_once

    ds_dir = small_dataset[0]
    made = {}

    def make(root):
        made["artifact"] = train_decoder_without(ds_dir, "passive", "ternary", {"001"}, root / "decoder_ternary")
        made["bundle"] = train_per_participant(ds_dir, "passive", "ternary", "calibrated", root / "bundle_ternary")
        (root / "paths.json").write_text(json.dumps({k: str(Path(v).relative_to(root)) for k, v in made.items()}))

    root = made_once(tmp_path_factory, "loop_assets", make)
    paths = {k: root / v for k, v in json.loads((root / "paths.json").read_text()).items()}
    return {"dataset": ds_dir, **paths}


@pytest.fixture
def node_args(loop_assets, tmp_path) -> dict[str, list[str]]:
    """Minimal --ros-args that let each node start on its own."""
    return {
        "fnirs_replay": ["-p", f"dataset_dir:={loop_assets['dataset']}", "-p", "participants:=001"],
        "decoder": ["-p", f"artifact:={loop_assets['artifact']}"],
        "sim": [],
        "learner": ["-p", f"run_dir:={tmp_path / 'run'}"],
        "recorder": ["-p", f"output_dir:={tmp_path / 'bag'}"],
        "viz": ["-p", "port:=0"],
    }
