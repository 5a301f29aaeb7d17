"""The sweep CLI's cheap commands (in-process) and its exit codes."""

import json

from neuroloop_nodes.experiments.sweep_cli import main


def test_expand_presets_and_cost(capsys):
    assert main(["expand", "--preset", "small", "--names"]) == 0
    out = capsys.readouterr().out
    assert "none-s0\tmain" in out and '"trials": 33' in out
    assert main(["presets"]) == 0
    assert "paper" in capsys.readouterr().out
    assert main(["cost", "--preset", "paper", "--env-step-ms", "1", "--update-ms", "10", "--workers", "2",
                 "--cluster-cpus", "100"]) == 0
    cost = json.loads(capsys.readouterr().out)
    # per trial: 4.3M env steps x 1 ms + 43k updates x 10 ms + 431 evaluations x 1250 steps x 0.8 ms
    assert cost["trials"] == 485
    assert abs(cost["trial_s_median"] - (4300 + 430 + 431 * 1250 * 0.0008)) < 1
    # packed: 485 equal trials on 2 workers end with one running alone
    longest_h = cost["trial_s_median"] / 3600
    assert cost["cpu_hours"] / 2 <= cost["local_wall_hours"] <= cost["cpu_hours"] / 2 + longest_h


def test_overrides_and_bad_input(capsys, tmp_path):
    assert main(["expand", "--preset", "small", "--set", "total_steps=5000"]) == 0
    assert '"total_steps_per_trial": 5000' in capsys.readouterr().out
    assert main(["expand", "--preset", "nope"]) == 2
    assert "presets: [" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nstudies: {m: {condition: qaug}}\n")
    assert main(["expand", "--sweep", str(bad)]) == 2
    assert "studies.m.condition" in capsys.readouterr().err
