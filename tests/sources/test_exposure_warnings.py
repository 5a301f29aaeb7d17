"""Opening a port on purpose is named in a warning: a user's own LSL configuration, a player outside a
private network namespace, a Fast DDS profile of the user's own; NeuroLoop's own settings warn nothing."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from neuroloop_nodes import loopback

REPO = Path(__file__).resolve().parents[2]

PY = str(REPO / ".venv" / "bin" / "python")


def _run(code: str, **env) -> subprocess.CompletedProcess:
    e = {k: v for k, v in os.environ.items() if k not in ("NEUROLOOP_LSL_CONFIG", "LSLAPICFG")}
    e.update(env, PYTHONPATH=str(REPO / "neuroloop_nodes"))
    return subprocess.run([PY, "-c", code], env=e, capture_output=True, text=True, timeout=60)


def test_a_users_own_lsl_config_is_named(tmp_path):
    cfg = tmp_path / "lab_lsl_api.cfg"
    cfg.write_text("[ports]\nIPv6 = disable\n")
    r = _run("from neuroloop_nodes.sources.lsl import use_loopback_config; print(use_loopback_config())",
             NEUROLOOP_LSL_CONFIG=str(cfg))
    assert r.returncode == 0, r.stderr
    assert f"NEUROLOOP_LSL_CONFIG={cfg} is a configuration of your own" in r.stderr
    ours = _run("from neuroloop_nodes.sources.lsl import use_loopback_config; print(use_loopback_config())")
    assert ours.returncode == 0 and "[WARN]" not in ours.stderr and ours.stdout.strip().endswith("lsl_api.cfg")


def test_a_users_own_dds_profile_is_kept_and_named(tmp_path):
    prof = tmp_path / "mine.xml"
    prof.write_text("<profiles/>")
    code = "from neuroloop_nodes.loopback import use_loopback_dds; print(use_loopback_dds())"
    r = _run(code, FASTRTPS_DEFAULT_PROFILES_FILE=str(prof))
    assert r.stdout.strip() == str(prof)
    assert f"FASTRTPS_DEFAULT_PROFILES_FILE={prof} is a Fast DDS profile of your own" in r.stderr
    r = _run(code, FASTRTPS_DEFAULT_PROFILES_FILE="")
    assert r.stdout.strip().endswith("fastdds_loopback.xml") and "[WARN]" not in r.stderr


def test_the_private_namespace_has_only_loopback(netns):
    """What ./nl up's LSL graph runs in: nothing but lo, and lo is up (a socket binds 127.0.0.1)."""
    code = ("import socket; from neuroloop_nodes.loopback import private_network; "
            "s = socket.create_server(('127.0.0.1', 0)); print(private_network(), s.getsockname()[0])")
    r = subprocess.run([PY, "-m", "neuroloop_nodes.loopback", "private", "--", PY, "-c", code],
                       env={**os.environ, "PYTHONPATH": str(REPO / "neuroloop_nodes")}, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["True", "127.0.0.1"]
    assert "private namespace" in r.stderr
    assert loopback.private_network() is False or sys.platform != "linux"  # the test itself is not in one
