"""Issue 40 item 3: `./nl up` runs two simulated robots only where the second has a core of its own."""

import subprocess
import sys
from pathlib import Path

from neuroloop_nodes.tools.sims import TWO_SIMS_MIN_CORES, graph_for, sims_for

REPO = Path(__file__).resolve().parents[2]


def test_two_sims_only_with_a_core_for_the_second():
    assert [sims_for(n) for n in (1, 2, 3)] == [1, 1, 1]
    assert sims_for(TWO_SIMS_MIN_CORES) == 2 and sims_for(64) == 2
    assert graph_for(2)[0] == "loop" and "0.89x" in graph_for(2)[1]
    assert graph_for(16)[0] == "loop_2sims"


def test_the_choice_follows_the_cores_this_process_may_use():
    # taskset limits the affinity mask as a container's cpuset does: one core -> one sim
    r = subprocess.run(["taskset", "-c", "0", sys.executable, "-m", "neuroloop_nodes.tools.sims"], capture_output=True,
                       text=True, env={"PYTHONPATH": str(REPO / "neuroloop_nodes"), "PATH": "/usr/bin:/bin"})
    assert r.returncode == 0 and r.stdout.strip() == "loop" and "1 core(s): one simulated robot" in r.stderr
    assert 'graph="$("$VENV/bin/python" -m neuroloop_nodes.tools.sims)"' in (REPO / "nl").read_text()
