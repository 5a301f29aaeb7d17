"""Shared test set-up: CPU-friendly torch, safe ROS environment."""

import os
from pathlib import Path

import pytest

# Never let DDS leave loopback, and type-check message fields.
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_PYTHON_CHECK_FIELDS"] = "1"
REPO = Path(__file__).resolve().parents[1]
# ... and bind every DDS socket to loopback (config/fastdds_loopback.xml), in this process and the nodes it starts
os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(REPO / "neuroloop_nodes" / "config" / "fastdds_loopback.xml")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")

try:  # property-based tests: the same examples on every run (a clean-clone CI run is reproducible), no
    # time-based health checks (two cores shared with other tests); NEUROLOOP_HYPOTHESIS=explore draws anew.
    # Float strategies say allow_subnormal=False: the learner turns on flush-to-zero for the whole process.
    from hypothesis import HealthCheck, settings

    settings.register_profile("neuroloop", derandomize=True, deadline=None,
                              suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
    settings.register_profile("explore", deadline=None,
                              suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
    settings.load_profile("explore" if os.environ.get("NEUROLOOP_HYPOTHESIS") == "explore" else "neuroloop")
except ImportError:  # pragma: no cover - hypothesis is in requirements.txt
    pass
SHARED_FIXTURES = REPO.parent / "shared" / "fixtures" / "fnirs2rl"


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO


@pytest.fixture(scope="session")
def fnirs2rl_fixtures() -> Path:
    if not SHARED_FIXTURES.is_dir():
        pytest.skip("../shared/fixtures/fnirs2rl not present")
    return SHARED_FIXTURES


def made_once(tmp_path_factory, name: str, make) -> Path:
    """The directory ``name``, filled by ``make(dir)`` once per test run: under pytest-xdist every
    worker has its own session, so a session fixture would be made once per worker (2-11 s each);
    here the first worker makes it in the run's shared temporary root, under a lock, and the others
    reuse it. Its users only read it."""
    from filelock import FileLock

    if os.environ.get("PYTEST_XDIST_WORKER") is None:
        out = tmp_path_factory.mktemp(name)
        make(out)
        return out
    out = tmp_path_factory.getbasetemp().parent / name
    done = out.with_name(name + ".made")  # beside it: its users list its files
    with FileLock(str(out) + ".lock"):
        if not done.is_file():
            if out.exists():  # a worker that died half-way: start again
                import shutil

                shutil.rmtree(out)
            out.mkdir()
            make(out)
            done.touch()
    return out


def _dataset(tmp_path_factory, name: str, **cfg) -> tuple[Path, dict]:
    import json

    from neuroloop_nodes.data.loader import SYNTHETIC_MARKER
    from neuroloop_nodes.data.synthetic import SyntheticConfig, generate_dataset

    out = made_once(tmp_path_factory, name, lambda d: generate_dataset(d, SyntheticConfig.small(**cfg)))
    return out, json.loads((out / SYNTHETIC_MARKER).read_text())  # the metadata generate_dataset returned


@pytest.fixture(scope="session")
def small_dataset(tmp_path_factory):
    """A --small synthetic dataset (3 passive + 3 active, ~1 min each; a few seconds), made once per run."""
    return _dataset(tmp_path_factory, "synthetic_small", seed=3)


@pytest.fixture(scope="session")
def small_v3_dataset(tmp_path_factory):
    """small_dataset's robot episodes with generator v3's causal response (data/causal.py)."""
    return _dataset(tmp_path_factory, "synthetic_small_v3", seed=3, response="causal")


def netns_prefix() -> list[str] | None:
    """``unshare --net`` when this process may make a private network namespace (root), else None.

    Tests that start LSL or a Ray cluster run inside one: it holds only a loopback interface, so
    nothing their discovery sends can leave the machine even if a configuration were wrong."""
    import shutil
    import subprocess

    if os.geteuid() != 0 or not shutil.which("unshare") or not shutil.which("ip"):
        return None
    probe = subprocess.run(["unshare", "--net", "true"], capture_output=True)
    return ["unshare", "--net"] if probe.returncode == 0 else None


@pytest.fixture(scope="session")
def netns() -> list[str]:
    """The command prefix that runs a command in a private network namespace (see netns_prefix)."""
    prefix = netns_prefix()
    if prefix is None:
        if os.environ.get("CI"):
            pytest.fail("LSL and Ray tests need root and unshare (a private network namespace); CI has both")
        pytest.skip("LSL and Ray tests run in a private network namespace: needs root, unshare and ip")
    return prefix


@pytest.fixture()
def tmpfs(tmp_path):
    """``mount(size)`` -> a fresh tmpfs of that size ("2m", "24m") under tmp_path: a disk that fills
    up for real. Skips where this process may not mount (not root, no mount namespace)."""
    import subprocess

    mounted = []

    def mount(size: str):
        mnt = tmp_path / f"disk{len(mounted)}"
        mnt.mkdir()
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)], capture_output=True, text=True)
        if r.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
        mounted.append(mnt)
        return mnt

    yield mount
    for mnt in mounted:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


# The longest test files (seconds on a 2-core Zen 2 EPYC, 2026-12-24), handed to the xdist workers first:
# with --dist loadfile a long file that starts last leaves the other worker idle while it runs.
# Graph runs alternate with learning runs, so the two workers seldom run two graphs at once.
LONGEST_FIRST = ("tests/ros/test_loop.py", "tests/agent/test_learner.py", "tests/ros/test_workspace.py",
                 "tests/experiments/test_runner.py", "tests/ros/test_network_exposure.py",
                 "tests/decoders/test_label_strength.py", "tests/ros/test_lsl_loop.py", "tests/tools/test_entry_points.py",
                 "tests/ros/test_recording.py", "tests/experiments/test_ray_cluster.py", "tests/sources/test_lsl.py")


def pytest_collection_modifyitems(config, items):
    rank = {path: i for i, path in enumerate(LONGEST_FIRST)}

    def key(item):
        path = item.nodeid.split("::", 1)[0]
        return rank.get(path, len(rank))

    items.sort(key=key)  # stable: the order within a file, and of the other files, is kept
