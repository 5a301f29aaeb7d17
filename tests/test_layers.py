"""The core's layers and the absence of import cycles (.importlinter), checked with import-linter."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_the_import_linter_contracts_hold():
    lint = Path(sys.executable).with_name("lint-imports")
    env = dict(os.environ, PYTHONPATH=str(REPO / "neuroloop_nodes"))
    p = subprocess.run([str(lint), "--config", str(REPO / ".importlinter"), "--no-cache"], cwd=REPO, env=env,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout[-4000:] + p.stderr[-2000:]
    assert "2 kept, 0 broken" in p.stdout


def test_a_layer_violation_is_caught(tmp_path):
    """The contract can fail: a data module that imports the agent breaks it."""
    import shutil

    pkg = tmp_path / "neuroloop_nodes"
    shutil.copytree(REPO / "neuroloop_nodes" / "neuroloop_nodes", pkg, ignore=shutil.ignore_patterns("__pycache__"))
    (pkg / "data" / "upward.py").write_text("from neuroloop_nodes.agent import config  # noqa\n")
    lint = Path(sys.executable).with_name("lint-imports")
    p = subprocess.run([str(lint), "--config", str(REPO / ".importlinter"), "--no-cache"], cwd=tmp_path,
                       env=dict(os.environ, PYTHONPATH=str(tmp_path)), capture_output=True, text=True, timeout=300)
    assert p.returncode != 0 and "neuroloop_nodes.data.upward -> neuroloop_nodes.agent" in p.stdout
