"""The run summary: balanced accuracy per window source and the line comparing with the committed Baseline."""

from neuroloop_nodes.loop.summary import baseline_comparison, write_summary


def _row(steps, success):
    return {"env_steps": steps, "injected_steps": 16200, "episodes": 10, "updates": 5, "success_rate": success,
            "mean_return": -40.0, "wall_s": 1.0}


def test_baseline_comparison_interpolates_the_committed_curve():
    assert "Baseline 0.00" in baseline_comparison([_row(120000, 0.4)]) and "0.40 here" in baseline_comparison(
        [_row(120000, 0.4)])
    assert "Baseline 0.10" in baseline_comparison([_row(475000, 0.9)])
    assert "ends at 500000" in baseline_comparison([_row(900000, 0.9)])
    assert "no evaluation" in baseline_comparison([])
    # the curve of the run's own schedule: every 4 episodes reaches 0.5 near 130k
    line = baseline_comparison([_row(130000, 0.7)], schedule_every=4)
    assert "Baseline 0.52" in line and "every 4 episodes" in line and "0.70 here" in line
    assert "no committed Baseline" in baseline_comparison([_row(1000, 0.0)], schedule_every=7)
    # another demonstration set (here: none injected) is not compared with the default set's Baseline
    other = {**_row(130000, 0.7), "injected_steps": 0}
    assert "no committed Baseline" in baseline_comparison([other], schedule_every=4) and "0 injected" in \
        baseline_comparison([other], schedule_every=4)


def test_summary_reports_balanced_accuracy(tmp_path):
    # simulated participant: 9 "not optimal" windows all decoded right, 1 optimal decoded wrong
    decoded = [(1, 1, (1, 0.9, 0.0))] * 9 + [(1, 0, (1, 0.9, 0.0))]
    md = write_summary(tmp_path, [_row(0, 0.0), _row(20000, 0.1)], {"config": {}}, decoded, "binary").read_text()
    assert "accuracy 0.90, balanced accuracy 0.50" in md
    assert "committed Baseline" in md


def test_the_default_set_of_each_generator_gets_its_own_baseline():
    v2 = {**_row(100000, 0.5), "injected_steps": 25950}
    line = baseline_comparison([v2], schedule_every=4)
    assert "generator v2" in line and "Baseline 0.60" in line
    assert "generator-v1" in baseline_comparison([_row(100000, 0.5)], schedule_every=4)


def test_a_run_at_nl_ups_schedule_stands_against_the_committed_references(tmp_path):
    """At ./nl up's schedule on the default data the summary compares with the live study's
    feedback-off and the tuned-Baseline curves (config/reference_curves.yaml), not an older curve."""
    rows = [{**_row(0, 0.0), "injected_steps": 25950}, {**_row(120000, 0.92), "injected_steps": 25950}]
    cfg = {"env_id": "FetchPickAndPlace-v4", "schedule": {"every": 4}}
    md = write_summary(tmp_path, rows, {"config": cfg, "machine": "AMD EPYC, AVX-512 + BF16"}, None,
                       "continuous").read_text()
    assert "- this run reached 0.9 at 120,000 env steps, feedback off (live study) at a median" in md
    assert "tuned Baseline (no neural signal) at a median 145,000 (sooner by 25,000)" in md
    assert "committed Baseline curve" not in md and "0.44 / 0.44" not in md
    # on an AVX2-only EPYC the tuned Baseline is the one measured there (section 5's replicate)
    md = write_summary(tmp_path, rows, {"config": cfg, "machine": "AMD EPYC, AVX2"}, None, "continuous").read_text()
    line = next(ln for ln in md.splitlines() if "tuned Baseline (no neural signal) at a median" in ln)
    assert "AMD EPYC, AVX2;" in line and "replicate_avx2" in line, line
    assert "- machine: AMD EPYC, AVX2" in md
