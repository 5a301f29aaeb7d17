"""The run report page (report/page.py): its statistics, and a page built from the committed sample bag."""

from __future__ import annotations

import base64
import re

import numpy as np
import pytest
import yaml

from neuroloop_nodes.report.page import balanced_accuracy, wilson_interval, write_report

from ..conftest import REPO


def test_wilson_interval_matches_known_values():
    lo, hi = wilson_interval([0, 25, 5], [25, 25, 10])
    # 0/25: upper bound 0.133 (not 0 as the normal approximation says); 25/25 mirrors it; 5/10: 0.237-0.763
    np.testing.assert_allclose(lo, [0.0, 0.8668, 0.2366], atol=1e-3)
    np.testing.assert_allclose(hi, [0.1332, 1.0, 0.7634], atol=1e-3)
    lo, hi = wilson_interval([0], [0])
    assert (lo[0], hi[0]) == (0.0, 1.0)


def test_balanced_accuracy_weights_each_true_class_equally():
    # 9 of class 1 right, the one class-0 window wrong: accuracy 0.9, balanced 0.5
    assert balanced_accuracy([1] * 9 + [0], [1] * 10) == pytest.approx(0.5)
    assert balanced_accuracy([0, 0, 1, 1], [0, 1, 1, 1]) == pytest.approx(0.75)


def _run_dir(tmp_path):
    run = tmp_path / "loop_x"
    run.mkdir()
    rows = ["run,env_steps,injected_steps,success_rate,mean_return,eval_episodes,wall_s",
            "x,0,0,0.0,-50.0,25,1.0", "x,1000,500,0.2,-45.0,25,11.0", "x,2000,500,0.4,-40.0,25,21.0"]
    (run / "eval.csv").write_text("\n".join(rows) + "\n")
    cfg = {"seed": 0, "env_id": "FetchPickAndPlace-v4", "demos": {"granularity": "binary", "finetune_threshold": 0.0},
           "augmentation": {"condition": "all", "labels": "decoded", "mu_q": [1.0, -0.1, -1.0],
                            "mu_reward": [0.0, -0.5, -1.0], "mu_priority": [1.0, -0.1, -1.0], "beta_q": 2.0}}
    (run / "config.yaml").write_text(yaml.safe_dump(cfg))
    (run / "feedback_applied.csv").write_text(
        "source,episode_id,step,window_index,predicted_class,confidence,error_estimate\n"
        "demonstration,1,0,3,0,0.5,nan\ndemonstration,1,1,3,1,1.0,nan\nonline,0,0,9,1,1.0,nan\n")
    return run


def test_page_from_the_sample_bag_is_self_contained(tmp_path):
    run = _run_dir(tmp_path)
    page = write_report(run, bag=REPO / "bags" / "sample_loop", video=False).read_text()
    assert page.startswith("<!doctype html>") and "report.html" not in page
    # every image is inline and decodes as a PNG; nothing is fetched from anywhere
    imgs = re.findall(r'<img[^>]* src="([^"]+)"', page)
    assert len(imgs) == 5, imgs
    for src in imgs:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert not re.search(r'(src|href)="(https?:)?//', page)
    text = re.sub(r"<[^>]+>", " ", page)
    assert "3 evaluations of 25 deterministic episodes each; last at 2000 env steps: success 0.40 (95 % interval 0.23-0.59)" in text
    assert re.search(r"recorded windows: balanced accuracy 0\.\d\d, accuracy 0\.\d\d over \d+ windows", text)
    # condition "all" augments three quantities; beta_q = 2 doubles the Q bonus:
    # binary, mapping "index" (y = 1 -> mu[1]): demonstration steps 2 * 0.5 * mu_q[0] = 1.0 and
    # 2 * 1.0 * mu_q[1] = -0.2; online 2 * 1.0 * mu_q[1] = -0.2
    assert ("decoded q bonus before any control or centring, demonstration transitions: mean +0.400, "
            "median +0.400, 50% positive, over 2") in text
    assert "decoded q bonus before any control or centring, online transitions: mean -0.200" in text
    assert "decoded reward bonus before any control or centring, demonstration transitions: mean -0.250" in text
    assert "decoded priority bonus before any control or centring, online transitions: mean -0.100" in text
    from neuroloop_nodes.recording.reader import BagReader

    n_feedback = BagReader(REPO / "bags" / "sample_loop").topics["/neural_feedback"].message_count
    assert re.search(rf"windows decoded\s+{n_feedback} \(", text)
    assert "video not rendered" in text


def test_page_says_what_is_missing(tmp_path):
    run = _run_dir(tmp_path)
    (run / "feedback_applied.csv").unlink()
    page = write_report(run, video=True).read_text()
    assert "no bag found" in page and "no feedback_applied.csv" in page
    assert "no checkpoint.pt in the run directory" in page


def test_the_video_options_are_the_sections_fields_and_a_bad_one_is_named(tmp_path, capsys):
    """Issue 38: ./nl report's --video-* options come from VideoConfig (one default each, shared with
    report/video.py's own command line); a bad value exits 2 naming it and writes no page."""
    from neuroloop_nodes.report.page import main

    run = _run_dir(tmp_path)
    assert main([str(run), "--no-video", "--video-stride", "0"]) == 2
    assert "parameter 'stride' must be in [1, inf], got 0" in capsys.readouterr().err
    assert not (run / "report.html").exists()
    assert main([str(run), "--no-video", "--video-episodes", "3"]) == 0 and (run / "report.html").is_file()


def test_the_learning_curve_stands_against_the_committed_references(tmp_path):
    """The page draws the committed feedback-off and tuned-Baseline curves and says where the run
    stands: against each reference's median first evaluation at 0.9 once the run reached it,
    otherwise against the reference's median success at the run's last evaluation."""
    from neuroloop_nodes.loop.curves import load_references, standing

    refs = load_references("FetchPickAndPlace-v4")
    assert set(refs) == {"feedback_off", "tuned_baseline"}
    for ref in refs.values():
        assert len(ref["env_steps"]) == len(ref["median_success"]) == len(ref["min_success"]) == len(ref["max_success"])
        assert ref["seeds"] >= 5 and ref["machine"]
        assert np.all(np.diff(ref["median_success"][-5:]) >= 0) and ref["median_success"][-1] >= 0.9
    assert load_references("FetchReach-v4") == {}  # another task: no reference applies
    # one kind on two CPUs: a run takes its own CPU's curve, else the kind's first
    assert load_references("FetchPickAndPlace-v4", "AMD EPYC, AVX2")["tuned_baseline"]["machine"] == "AMD EPYC, AVX2"
    assert load_references("FetchPickAndPlace-v4", "AMD EPYC, AVX2")["feedback_off"] == refs["feedback_off"]
    assert load_references("FetchPickAndPlace-v4", "Intel Xeon, AMX") == refs
    off = refs["feedback_off"]["median_first_eval_at_0.9"]
    lines = standing(np.array([0.0, off - 10000.0]), np.array([0.0, 0.92]), refs)
    assert f"this run reached 0.9 at {off - 10000:,} env steps, feedback off (live study) at a median {off:,} " \
           f"(sooner by 10,000)" in lines[0]
    lines = standing(np.array([0.0, 50000.0]), np.array([0.0, 0.1]), refs)
    assert lines[1].startswith("at 50,000 env steps this run has 0.10, tuned Baseline (no neural signal) a median 0.00")
    run = _run_dir(tmp_path)
    text = re.sub(r"<[^>]+>", " ", write_report(run, video=False).read_text())
    assert "at 2,000 env steps this run has 0.40, feedback off (live study) a median 0.00" in text
    plain = re.sub(r"<[^>]+>", " ", write_report(run, video=False, references=False).read_text())
    assert "feedback off" not in plain


def test_the_page_shows_the_bonus_the_learner_applied_with_its_sign(tmp_path):
    """Issue 36: the raw decoded bonus was drawn as "applied" (+0.260) where the learner applied the
    centred value (negative). applied.json, from a real learner, is what the page reports."""
    import dataclasses
    import json

    import numpy as np

    from neuroloop_nodes.agent.config import AugmentationConfig, FeedbackConfig, LearnerConfig
    from neuroloop_nodes.agent.learner import EnvSpec, Learner
    from neuroloop_nodes.sim.fetch import make_env
    from neuroloop_nodes.types import Feedback, Granularity

    cfg = dataclasses.replace(LearnerConfig(), augmentation=AugmentationConfig(
        condition="q_augmentation", labels="constant", centre=True, online_centre=True),
        feedback=FeedbackConfig(mode="decoded"))
    env = make_env(cfg.env_id)
    learner = Learner(cfg, EnvSpec.from_env(env))
    env.reset(seed=0)
    for i, cls in enumerate(([0] * 50, [2] * 50)):  # a good episode, then a bad one: centred +1 and -1
        e = env.rollout(learner.policy(explore=True))
        e.episode_id = i
        e.labels = {"ternary": np.asarray(cls)}
        learner.add_episode(e, Feedback(Granularity.TERNARY, np.asarray(cls), np.ones(50, np.float32), None))
    summary = learner.applied_summary()
    assert summary["online_labels"] == "decoded" and summary["centring"] == "all_steps"
    assert summary["online_label_agreement"] == 1.0 and summary["online_bonus_entries"] == 100
    # centred by the running mean including the episode: +1 - 1 = 0 for the first, -1 - 0 = -1 after
    np.testing.assert_allclose(summary["online_mean_bonus"], -0.5, atol=1e-6)
    run = _run_dir(tmp_path)
    (run / "applied.json").write_text(json.dumps(summary))
    text = re.sub(r"<[^>]+>", " ", write_report(run, video=False).read_text())
    assert "applied to online steps (online labels decoded, centring all_steps): mean bonus -0.500, SD 0.500" in text
    assert "agreement of the labels with the truth 1.00" in text
    assert "applied online bonus 0% positive" in text
