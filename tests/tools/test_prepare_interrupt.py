"""Ctrl-C during ./nl up's data generation is one line and exit 130, from the parent and its workers
alike, never a KeyboardInterrupt traceback (issue 39)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time


def test_ctrl_c_while_the_dataset_is_generated(tmp_path, repo_root):
    env = {**os.environ, "PYTHONPATH": str(repo_root / "neuroloop_nodes")}
    proc = subprocess.Popen([sys.executable, "-m", "neuroloop_nodes.tools.prepare",
                             "--params", str(repo_root / "neuroloop_nodes/config/loop.yaml"), "--work", str(tmp_path),
                             "--out", str(tmp_path / "params.yaml")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob("synthetic_v3/*")) and time.monotonic() < deadline:
        time.sleep(0.5)  # generation has started (its workers too)
    time.sleep(3.0)
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole process group
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, (proc.returncode, err[-2000:])
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err[-2000:]
    assert "[prepare] stopped (Ctrl-C)" in err
    assert not (tmp_path / "synthetic_v3" / "SYNTHETIC_DATASET.json").exists()  # cut short: made again next time
    assert not (tmp_path / "params.yaml").exists()
