"""Run a test script in a private network namespace (only loopback exists there), so that
discovery traffic (LSL multicast, Ray, DDS) provably cannot leave the machine."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import pytest


def netns_prefix() -> list[str] | None:
    if os.geteuid() != 0 or not shutil.which("unshare") or not shutil.which("ip"):
        return None
    probe = subprocess.run(["unshare", "--net", "true"], capture_output=True)
    return ["unshare", "--net"] if probe.returncode == 0 else None


def run_in_netns(script: str, what: str, env: dict, timeout: float = 120) -> subprocess.CompletedProcess:
    """``python -c script`` with ``env`` inside a new network namespace; skip (fail in CI) without one."""
    prefix = netns_prefix()
    if prefix is None:
        if os.environ.get("CI"):
            pytest.fail(f"{what} tests need root and unshare (a private network namespace); CI has both")
        pytest.skip(f"{what} tests run in a private network namespace: needs root, unshare and ip")
    cmd = prefix + ["sh", "-c", f'ip link set lo up && exec "{sys.executable}" -c "$0"', script]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
