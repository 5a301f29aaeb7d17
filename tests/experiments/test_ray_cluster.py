"""A sweep on a real two-node Ray cluster (separate `ray start` processes on 127.0.0.1, in a private
network namespace): trials land on both nodes; a worker node killed mid-sweep costs a retry, not
the sweep."""

import json
import os
import subprocess
import sys
import textwrap
import time

import yaml

from .conftest import REPO

SCRIPT = textwrap.dedent("""
    import json, os, subprocess, sys, time
    from pathlib import Path
    from neuroloop_nodes.experiments.raycluster import LocalCluster
    from neuroloop_nodes.experiments.store import ResultsStore
    a = json.loads(os.environ["NL_TEST_ARGS"])
    cluster = LocalCluster(n_workers=1, cpus_per_node=1, port=a["port"])
    try:
        cluster.start()
        assert cluster.wait_for_nodes() == 2, "the worker node did not join"
        cli = subprocess.Popen([sys.executable, "-m", "neuroloop_nodes.experiments.sweep_cli", "run", "--sweep", a["sweep"],
                                "--out", a["out"], "--ray", cluster.address, "--retries", "1", "--no-report",
                                "--trial-fn", "tests.experiments.fake_trials:slow_trial"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        store, names = ResultsStore(Path(a["out"]) / "fake"), a["names"]
        killed, deadline = None, time.time() + 90
        while killed is None and time.time() < deadline and cli.poll() is None:
            time.sleep(0.1)
            worker_pids = set(cluster.node_pids(0))
            runs = {}
            for n in names:
                f = store.trial_dir(n) / "calls.txt"
                if f.is_file():
                    runs[n] = int(f.read_text().splitlines()[-1].split("pid=")[1])
            done = [n for n in runs if store.is_done(n)]
            running_on_worker = [n for n, pid in runs.items() if not store.is_done(n) and pid in worker_pids]
            if len(done) >= 2 and running_on_worker:
                killed = running_on_worker[0]
                cluster.kill_worker(0)
        out, err = cli.communicate(timeout=120)
        print(json.dumps({"rc": cli.returncode, "killed": killed, "outcome": out.strip().splitlines()[-1] if out.strip() else None,
                          "stderr": err[-4000:]}))
    finally:
        cluster.stop()
""")


def test_sweep_survives_a_lost_worker_node(tmp_path, fake_sweep, netns):
    d = fake_sweep.to_dict()
    d["base"]["total_steps"] = 3000  # 16 "evaluations" of 0.2 s: ~3 s per trial
    sweep = tmp_path / "fake.yaml"
    sweep.write_text(yaml.safe_dump(d))
    names = [t.name for t in fake_sweep.trials()]
    args = {"port": 6390 + (os.getpid() % 500) * 4, "sweep": str(sweep), "out": str(tmp_path / "out"), "names": names}
    env = dict(os.environ, PYTHONPATH=f"{REPO}{os.pathsep}{REPO / 'neuroloop_nodes'}", NL_TEST_ARGS=json.dumps(args),
               FAKE_TRIAL_SLEEP="0.2")
    cmd = netns + ["sh", "-c", f'ip link set lo up && exec "{sys.executable}" -c "$0"', SCRIPT]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=240, env=env)
    assert p.returncode == 0, p.stderr[-3000:]
    res = json.loads(p.stdout.strip().splitlines()[-1])
    assert res["killed"], f"no trial was caught running on the worker node: {res['stderr']}"
    assert res["rc"] == 0, res["stderr"]
    outcome = json.loads(res["outcome"])
    print(json.dumps(outcome))
    assert outcome["complete"] and outcome["done"] == len(names), outcome
    assert res["killed"] in outcome["retried"], outcome  # the trial that lost its node was retried and reported
    assert len(outcome["trials_per_node"]) == 2, outcome  # trials finished on both nodes
    assert "2 node(s)" in res["stderr"]


def test_the_cluster_finds_its_processes_by_a_long_command_line(monkeypatch):
    # the mark lies past column 80, where `ps -o args` cut it under pytest-xdist (COLUMNS=80)
    from neuroloop_nodes.experiments.raycluster import _is_descendant, _pids_with

    monkeypatch.setenv("COLUMNS", "80")
    mark = "nlray_mark_" + str(os.getpid())
    child = subprocess.Popen([sys.executable, "-c", "import subprocess, sys; subprocess.run(['sleep', '30'])",
                              "x" * 100, mark])
    try:
        deadline = time.time() + 10
        while time.time() < deadline and len(_pids_with(mark)) < 2:
            time.sleep(0.05)
        pids = _pids_with(mark)
        assert child.pid in pids, pids
        grandchildren = [p for p in pids if p != child.pid]
        assert grandchildren and all(_is_descendant(p, child.pid) for p in grandchildren), pids
    finally:
        for p in _pids_with(mark):
            os.kill(p, 9)
        child.kill()
        child.wait(timeout=10)
