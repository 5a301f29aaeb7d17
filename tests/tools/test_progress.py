"""./nl up's status line (tools/progress.py) and the launcher's console (tools/nl_cli.py, --log-dir)."""

import io

from neuroloop_nodes.tools.nl_cli import IMPORTANT, _Console, _total_steps
from neuroloop_nodes.tools.progress import format_line


def _status(**kw):
    s = dict(phase=1, env_steps=9000, injected_steps=1000, env_steps_per_second=100.0, last_eval_success=0.25,
             last_eval_env_steps=10000, feedback_applied=8500)
    s.update(kw)
    return s


def test_status_line_has_steps_success_feedback_windows_and_eta():
    line = format_line(_status(), windows=1234, total_steps=40000, elapsed_s=60)
    assert line == ("[loop] 10,000/40,000 env steps (25 %) | eval success 0.25 at 10,000 | feedback applied 8,500 | "
                    "windows decoded 1,234 | 100 steps/s | ETA 05:00 | online")
    assert "ETA 1:23:20" in format_line(_status(env_steps_per_second=1.0, env_steps=0, injected_steps=0), 0, 5000, 1)
    assert "eval success -" in format_line(_status(last_eval_success=float("nan")), 0, 100, 1)
    assert "ETA --:--" in format_line(_status(env_steps_per_second=0.0), 0, 100, 1)
    assert format_line(None, 7, 100, 3.2).startswith("[loop] starting (3 s)")


def test_console_keeps_one_status_line_below_the_messages():
    out = io.StringIO()
    c = _Console(out, tty=True)
    c.set_status("[loop] A")
    c.print("[learner] eval at 0 env steps")
    c.set_status("[loop] B")
    c.end()
    # each message clears the status line, prints, then redraws it; the status is redrawn in place
    assert out.getvalue() == ("\r\033[K[loop] A" "\r\033[K[learner] eval at 0 env steps\n[loop] A"
                              "\r\033[K[loop] B" "\n")
    pipe = io.StringIO()
    c = _Console(pipe, tty=False)
    c.set_status("[loop] A")
    c.print("x")
    assert pipe.getvalue() == "[loop] A\nx\n"


def test_only_lines_that_matter_reach_the_console(tmp_path):
    shown = ["[WARN] [1.0] [learner]: rejected online episode", "[ERROR] [1.0] [sim]: rejected policy weights",
             "Traceback (most recent call last):", "[INFO] [1.0] [learner]: eval at 10000 env steps: success 0.00",
             "[INFO] [1.0] [learner]: done: 150000 env steps; summary runs/x/summary.md"]
    hidden = ["[INFO] [1.0] [decoder]: 1000 windows decoded, 0 rejected",
              "[INFO] [1.0] [sim]: 200 episodes, 10000 steps (160 steps/s), policy v9"]
    assert all(IMPORTANT.search(s) for s in shown) and not any(IMPORTANT.search(s) for s in hidden)
    p = tmp_path / "params.yaml"
    p.write_text("learner:\n  ros__parameters:\n    total_steps: 1234\n")
    assert _total_steps(str(p)) == 1234 and _total_steps(None) == 0 and _total_steps(str(tmp_path / "nope")) == 0


def test_the_launcher_reads_a_nodes_cpu_seconds_and_says_where_the_cores_went():
    import os
    import subprocess
    import sys

    from neuroloop_nodes.tools.nl_cli import _cpu_line, _cpu_report, _cpu_seconds

    busy = subprocess.Popen([sys.executable, "-c", "import time\nt = time.process_time()\nwhile time.process_time() - t < 0.3: pass"])
    os.waitid(os.P_PID, busy.pid, os.WEXITED | os.WNOWAIT)  # exited, not reaped: a node that just ended
    assert _cpu_seconds(busy.pid) >= 0.25  # its whole CPU time is still there to read
    busy.wait()
    assert _cpu_seconds(os.getpid()) > 0
    assert _cpu_seconds(busy.pid) is None  # reaped: gone
    report = _cpu_report({"sim": 30.0, "learner": 90.0}, 100.0, (50.0, {"sim": 10.0, "learner": 20.0}))
    assert report["cores_busy"] == 1.2 and report["online"] == {"wall_s": 50.0, "cpu_s": {"sim": 20.0, "learner": 70.0},
                                                                  "cores_busy": 1.8}
    assert "online" not in _cpu_report({"sim": 1.0}, 2.0)  # the learner never said online
    line = _cpu_line({"sim": 30.0, "learner": 90.0}, 100.0)
    assert line == ("[launch] CPU per node over 100.0 s of wall time: learner 90.0 s (90%), sim 30.0 s (30%); "
                    "120.0 s in all")
