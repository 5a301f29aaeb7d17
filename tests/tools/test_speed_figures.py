"""benchmarks/speed.py reads a `./nl up` run directory's loop figures (issue 40's keys) from its own logs."""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import speed  # noqa: E402


def test_cores_busy_and_online_seconds_to_0_9_come_from_the_runs_logs(tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    (logs / "cpu.json").write_text(json.dumps({"wall_s": 10.0, "cpu_s": {}, "cores_busy": 1.1,
                                               "online": {"wall_s": 5.0, "cpu_s": {}, "cores_busy": 1.9}}))
    (logs / "learner.log").write_text(
        "[INFO] [100.0] [learner]: eval at 0 env steps: success 0.00, return -50.0\n"
        "[INFO] [150.5] [learner]: injected 519 demonstrations (25950 transitions) with baseline augmentation at 25950 env steps\n"
        "[WARN] [160.0] [learner]: something else\n"
        "[INFO] [300.0] [learner]: eval at 100000 env steps: success 0.88, return -20.0\n"
        "[INFO] [320.7] [learner]: eval at 105000 env steps: success 0.92, return -15.0\n")
    assert speed.nl_up_loop(tmp_path) == {"loop_cores_busy": 1.9, "loop_online_to_0.9_s": 170.2}
    (logs / "learner.log").write_text("[INFO] [1.0] [learner]: eval at 0 env steps: success 0.95, return -1.0\n")
    assert speed.nl_up_loop(tmp_path)["loop_online_to_0.9_s"] is None  # nothing injected: no online start to count from
    assert speed.nl_up_loop(tmp_path / "none") == {"loop_cores_busy": None, "loop_online_to_0.9_s": None}
