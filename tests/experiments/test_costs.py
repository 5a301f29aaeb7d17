"""Trial costs: measured CPU seconds, predictions for the rest, and the queue packed longest first."""

import json

import pytest

from neuroloop_nodes.configbase import ConfigError
from neuroloop_nodes.experiments.costs import CostModel, arm_key, pack, projected_s, read_cost_rows, read_cost_table
from neuroloop_nodes.experiments.runner import run_sweep
from neuroloop_nodes.experiments.store import ResultsStore
from neuroloop_nodes.experiments.sweep import SweepSpec
from neuroloop_nodes.experiments.sweep_cli import main

from .fake_trials import slow_trial


@pytest.fixture
def rated_sweep():
    """Baseline at two update rates and one method, two seeds each: six trials."""
    return SweepSpec.from_dict({
        "name": "rated", "seeds": [1, 2],
        "base": {"total_steps": 1000, "eval": {"every_steps": 500, "n_episodes": 2},
                 "schedule": {"unit": "episodes", "every": 2, "gradient_steps": 10}},
        "studies": {"slow": {"condition": "baseline", "set": {"schedule.every": 1}},
                    "fast": {"condition": ["baseline", "q_augmentation"]}},
    })


def test_packing_longest_first_beats_one_long_trial_left_for_last():
    # in this order the long trial starts when the others are done and runs alone
    assert pack([1, 1, 1, 1, 4], 2).wall_s == 6
    assert pack([4, 1, 1, 1, 1], 2).wall_s == 4
    p = pack([4, 1, 1, 1, 1], 2)
    assert p.cpu_s == 8 and p.busy == 1.0 and p.longest_s == 4
    # more workers than trials: the longest trial sets the wall time
    assert pack([3, 2], 64).wall_s == 3
    with pytest.raises(ConfigError, match="workers must be >= 1"):
        pack([1], 0)


def test_predictions_from_its_arm_then_its_rate_then_the_projection(rated_sweep):
    trials = {t.name: t for t in rated_sweep.trials()}
    assert len(trials) == 6
    slow = [n for n in trials if "-o" in n]  # the schedule override names its trials
    assert len(slow) == 2 and all(arm_key(n) == arm_key(slow[0]) for n in slow)
    base_fast = [n for n in trials if n.startswith("baseline") and n not in slow]
    qaug = [n for n in trials if n.startswith("q_augmentation")]
    model = CostModel(trials.values(), {slow[0]: 300.0, base_fast[0]: 100.0})
    assert model.predict(trials[slow[0]]).source == "measured"
    assert model.predict(trials[slow[1]]).cpu_s == 300.0 and model.predict(trials[slow[1]]).source == "arm"
    # q_augmentation has no measured seed, but the same updates per env step as the fast Baseline
    assert model.predict(trials[qaug[0]]).cpu_s == 100.0 and model.predict(trials[qaug[0]]).source == "rate"
    # nothing at its rate: the projection, scaled by how measured trials ran against theirs
    lone = CostModel(trials.values(), {slow[0]: 300.0})
    c = lone.predict(trials[qaug[0]])
    scale = 300.0 / projected_s(trials[slow[0]])
    assert c.source == "projected" and c.cpu_s == pytest.approx(projected_s(trials[qaug[0]]) * scale)
    order = [t.name for t in model.order(list(trials.values()))]
    assert set(order[:2]) == set(slow)  # the twice-as-dear schedule first
    assert model.sources(list(trials.values())) == {"measured": 2, "arm": 2, "rate": 2}


def test_a_cost_table_is_checked_and_names_what_it_expected(tmp_path):
    good = tmp_path / "time.csv"
    good.write_text("run,condition,process_cpu_s\nbaseline-s1,baseline,420.5\n")
    assert read_cost_table(good) == {"baseline-s1": 420.5}
    bad = tmp_path / "bad.csv"
    bad.write_text("name,seconds\nx,1\n")
    with pytest.raises(ConfigError, match=r"bad.csv: expected a 'trial' or 'run' column and a 'cpu_s'"):
        read_cost_table(bad)
    nan = tmp_path / "nan.csv"
    nan.write_text("trial,cpu_s\nx,soon\n")
    with pytest.raises(ConfigError, match=r"nan.csv line 2: cpu_s must be a number of seconds, got 'soon'"):
        read_cost_table(nan)
    with pytest.raises(ConfigError, match="no such file"):
        read_cost_table(tmp_path / "missing.csv")
    prose = tmp_path / "notes.md"
    prose.write_text("# Notes\nsome, text, with, more, commas, than, the, header\n")
    with pytest.raises(ConfigError, match=r"notes.md: expected a 'trial' or 'run' column"):
        read_cost_table(prose)
    binary = tmp_path / "model.bin"
    binary.write_bytes(b"\xff\xfe\x00\x81" * 50)
    with pytest.raises(ConfigError, match=r"model.bin: not a CSV text file"):
        read_cost_table(binary)
    steps = tmp_path / "steps.csv"
    steps.write_text("run,process_cpu_s,last_step\nx-s1,400,100000\ny-s1,50,\n")
    assert read_cost_rows(steps) == {"x-s1": (400.0, 100000), "y-s1": (50.0, None)}
    steps.write_text("run,process_cpu_s,last_step\nx-s1,400,later\n")
    with pytest.raises(ConfigError, match=r"steps.csv line 2: last_step must be a number of env steps, got 'later'"):
        read_cost_rows(steps)


def test_a_cost_measured_over_more_env_steps_than_the_budget_is_scaled_to_it(tmp_path, rated_sweep):
    trials = rated_sweep.trials()  # total_steps 1000
    name = trials[0].name
    tab = tmp_path / "time.csv"
    tab.write_text(f"run,process_cpu_s,last_step\n{name},400,4000\nother-s9,90,500\n")
    model = CostModel.for_sweep(trials, None, [tab])
    assert model.measured[name] == pytest.approx(100.0)  # 400 CPU-s over 4000 steps, 1000 in this budget
    assert model.measured["other-s9"] == 90.0  # it stopped within the budget: as measured


def test_the_runner_starts_the_dearest_trials_first_and_records_each_trials_cpu(tmp_path, rated_sweep):
    names = [t.name for t in rated_sweep.trials()]
    dear = names[-1]  # last in the sweep's own order
    table = tmp_path / "costs.csv"
    table.write_text("trial,cpu_s\n" + "".join(f"{n},{900 if n == dear else 10 + i}\n" for i, n in enumerate(names)))
    out = run_sweep(rated_sweep, tmp_path, workers=0, trial_fn=_costed_trial, cost_tables=[table])
    assert out.complete
    log = (tmp_path / "rated" / "runner.log").read_text()
    done = [line.split("done ", 1)[1].split(" ")[0] for line in log.splitlines() if " done " in line]
    assert done[0] == dear and done[1:] == [n for n in reversed(names) if n != dear]
    assert "queue: 6 trials longest first by predicted CPU (6 measured)" in log
    st = ResultsStore(tmp_path / "rated").status(dear)
    assert st["cpu"] == "Test CPU, family 1 model 2 stepping 3" and st["cpu_s"] == 12.0
    assert "12 CPU-s on Test CPU, family 1 model 2 stepping 3" in log  # the runner's line names it too


def _costed_trial(trial, root, demos=None, attempt=1, **kw):
    p = slow_trial(trial, root, demos, attempt, **kw)
    return dict(p, cpu="Test CPU, family 1 model 2 stepping 3", cpu_s=12.0)


def test_cost_command_projects_from_measured_costs(tmp_path, capsys, rated_sweep):
    import yaml

    sweep = tmp_path / "rated.yaml"
    sweep.write_text(yaml.safe_dump(rated_sweep.to_dict()))
    names = [t.name for t in rated_sweep.trials()]
    table = tmp_path / "costs.csv"
    table.write_text("run,process_cpu_s\n" + "".join(f"{n},{3600 if '-o' in n else 1800}\n" for n in names))
    assert main(["cost", "--sweep", str(sweep), "--costs", str(table), "--workers", "2", "--cluster-cpus", "4"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["cost_sources"] == {"measured": 6}
    assert got["cpu_hours"] == pytest.approx(4.0)
    assert got["local_wall_hours"] == pytest.approx(2.0)  # 1+1 | 0.5 x 4: packed, both workers end at 2 h
    assert got["cluster_4cpu_wall_hours"] == pytest.approx(1.0)
    assert main(["cost", "--sweep", str(sweep), "--costs", str(tmp_path / "none.csv")]) == 2
    assert "none.csv: no such file" in capsys.readouterr().err
