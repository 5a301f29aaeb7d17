"""`./nl lsl play` on the wrong kind of file says so in a line, never a traceback (issue 39)."""

from __future__ import annotations

import os
import subprocess
import sys


def _play(path, repo_root):
    env = {**os.environ, "PYTHONPATH": str(repo_root / "neuroloop_nodes"), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    return subprocess.run([sys.executable, "-m", "neuroloop_nodes.sources.lsl", "play", str(path), "--wait", "0"],
                          capture_output=True, text=True, timeout=120, env=env)


def test_a_file_where_a_dataset_or_xdf_is_expected_is_one_error_line(tmp_path, repo_root):
    csv = tmp_path / "001_RW_processed.csv"
    csv.write_text("a,b\n1,2\n")
    snirf = tmp_path / "x.snirf"
    snirf.write_bytes(b"not hdf5")
    for path in (csv, snirf, tmp_path / "missing_dir"):
        r = _play(path, repo_root)
        assert r.returncode == 2, (path, r.returncode, r.stderr[-500:])
        assert "Traceback" not in r.stderr and r.stderr.startswith("error: ") and str(path.name) in r.stderr
