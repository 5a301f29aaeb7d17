"""A sweep's trials with online feedback run the closed loop of loop/feedback.py: the factor
``online_feedback``, the ``closed_loop`` section, and a real short trial through the runner."""

from __future__ import annotations

import json

import pytest

from neuroloop_nodes.configbase import ConfigError
from neuroloop_nodes.experiments.sweep import SweepSpec


def _spec(studies, **extra):
    return SweepSpec.from_dict({"name": "online", "seeds": [1, 2],
                                "base": {"total_steps": 2600, "eval": {"every_steps": 100000, "n_episodes": 2}},
                                "defaults": {"granularity": "binary"}, "studies": studies, **extra})


def test_online_feedback_is_a_factor_of_the_neural_conditions_only():
    spec = _spec({"off": {"condition": "baseline", "online_feedback": ["decoded", "shuffled"]},
                  "on": {"condition": "q_augmentation", "labels": "constant",
                         "online_feedback": ["none", "decoded", "shuffled"]}},
                 closed_loop={"participant": "005"})
    names = sorted(t.name for t in spec.trials())
    # Baseline ignores it (one trial per seed); the neural arms get one per arm, named by it
    assert names == sorted(["baseline-passive-ft0-s1", "baseline-passive-ft0-s2",
                            *[f"q_augmentation+constant{arm}-binary-passive-tau0-ft0-beta1-s{s}"
                              for arm in ("", "+online-decoded", "+online-shuffled") for s in (1, 2)]])
    by = {t.name: t for t in spec.trials()}
    on = by["q_augmentation+constant+online-shuffled-binary-passive-tau0-ft0-beta1-s1"]
    assert on.online_feedback == "shuffled" and on.config["feedback"]["mode"] == "shuffled"
    assert not any(k.startswith("_online") for k in on.config)  # no private key in the learner's config
    assert on.learner_config().feedback.mode == "shuffled" and on.learner_config().feedback.credit == "response"
    plain = by["q_augmentation+constant-binary-passive-tau0-ft0-beta1-s1"]
    assert plain.online_feedback == "none" and plain.config["feedback"]["mode"] == "off"
    assert spec.closed_loop_config().participant == "005"
    # the closed_loop section's credit is the online trials' feedback.credit
    fwd = _spec({"on": {"condition": "q_augmentation", "online_feedback": "decoded"}},
                closed_loop={"participant": "005", "credit": "forward_fill"})
    assert {t.config["feedback"]["credit"] for t in fwd.trials()} == {"forward_fill"}


def test_a_sweep_without_online_feedback_keeps_its_trials_and_hashes(repo_root):
    """Adding the factor renamed nothing: the small preset's trials keep the names and config hashes
    they had before it (taken from the code before the change), so finished trials are not rerun."""
    from neuroloop_nodes.experiments.sweep import load_sweep

    spec = load_sweep(repo_root / "neuroloop_nodes" / "config" / "sweeps" / "small.yaml")
    by = {t.name: t for t in spec.trials()}
    assert len(by) == 33
    assert by["none-s0"].config_hash == "15e8695074c73c81"
    assert by["q_augmentation-ternary-passive-tau0-ft0-beta1-s0"].config_hash == "ed619c7dc327c0ca"
    assert all(t.online_feedback == "none" for t in by.values())


def test_closed_loop_trials_keep_their_config_hashes(repo_root):
    """The arm left the config dict for a field of the trial: the hashes of finished closed-loop trials
    are the ones they were written with (taken from the code before the change)."""
    from neuroloop_nodes.experiments.sweep import load_sweep

    spec = load_sweep(repo_root / "neuroloop_nodes" / "config" / "sweeps" / "signal_matched.yaml")
    by = {t.name: t for t in spec.trials()}
    t = by["q_augmentation+constant+online-decoded-continuous-passive-tau0-ft0-beta1-oc4b1e9-s2"]
    assert t.online_feedback == "decoded" and t.config_hash == "0473c195bf54bc46"


@pytest.mark.parametrize("section, msg", [
    ({"participant_model": "telepathic"}, "closed_loop.participant_model"),
    ({"credit": "sometimes"}, "closed_loop.credit"),
    ({"partcipant": "005"}, "closed_loop.partcipant"),
    ({"participant": "P5"}, "closed_loop.participant"),
    ({"stride_steps": 0}, "closed_loop.participant_stride_steps"),  # the old name is read as the new
    ({"stride_steps": 5, "participant_stride_steps": 5}, "closed_loop.stride_steps is closed_loop.participant_stride_steps's old name"),
])
def test_a_bad_closed_loop_section_is_refused_with_its_key(section, msg):
    with pytest.raises(ConfigError, match=msg.replace(".", r"\.")):
        _spec({"on": {"condition": "q_augmentation", "online_feedback": "decoded"}}, closed_loop=section)


def test_online_feedback_is_not_a_set_key():
    with pytest.raises(ConfigError, match="augmentation.online_labels"):
        _spec({"on": {"condition": "q_augmentation", "set": {"augmentation.online_labels": "decoded"}}})
    with pytest.raises(ConfigError, match="feedback.mode is the factor online_feedback"):
        _spec({"on": {"condition": "q_augmentation", "set": {"feedback.mode": "decoded"}}})
    with pytest.raises(ConfigError, match="online_feedback"):
        _spec({"on": {"condition": "q_augmentation", "online_feedback": "telepathy"}})


def test_a_closed_loop_trial_runs_through_the_runner(small_v3_dataset, tmp_path):
    """One real trial: the runner fits the participant's per-participant decoder once, the trial's
    online episodes wait for the causal participant's decoded windows, and the trial leaves what the
    study scripts read (closed_loop.json, machine.txt, time.txt, results.csv, injection.json)."""
    from neuroloop_nodes.experiments.runner import run_sweep

    root, _ = small_v3_dataset
    spec = SweepSpec.from_dict({
        "name": "online", "seeds": [0], "dataset": {"dir": str(root)},
        "closed_loop": {"participant": "001"},
        "base": {"total_steps": 2600, "torch_threads": 1, "eval": {"every_steps": 100000, "n_episodes": 2},
                 "schedule": {"unit": "episodes", "every": 4, "gradient_steps": 2},
                 "demos": {"decoder": "lda", "fitting": "crossfit"}, "augmentation": {"online_centre": True}},
        "defaults": {"granularity": "binary", "task": "passive"},
        "studies": {"on": {"condition": "q_augmentation", "online_feedback": "decoded"}}})
    outcome = run_sweep(spec, tmp_path, workers=0, log=lambda s: None)
    assert outcome.done == ["q_augmentation+online-decoded-binary-passive-tau0-ft0-beta1-s0"], outcome.as_dict()
    trial = tmp_path / "online" / "trials" / outcome.done[0]
    s = json.loads((trial / "closed_loop.json").read_text())
    assert s["status"] == "done" and s["online_feedback"] == "decoded" and s["env_steps"] >= 2600
    assert s["windows"] > 10 and s["feedback_applied"] > 0 and s["feedback_missing"] == 0
    assert (trial / "machine.txt").read_text().strip() and "user_s" in (trial / "time.txt").read_text()
    assert "family" in (trial / "cpu.txt").read_text()
    assert (trial / "results.csv").is_file() and (trial / "injection.json").is_file()
    assert list((tmp_path / "online" / "decoders").glob("passive_binary_*_per_participant.skops"))


def test_the_matched_preset_instruments_every_arm_alike_and_names_the_drivers_trials(repo_root):
    """signal_matched (issue 36): TensorBoard off in every arm, the Baseline included; the online rule
    and the mean-matched controls are factors; drive.sh's --only names are its trials."""
    import re
    import subprocess

    from neuroloop_nodes.experiments.sweep import load_sweep

    spec = load_sweep(repo_root / "neuroloop_nodes" / "config" / "sweeps" / "signal_matched.yaml")
    by = {t.name: t for t in spec.trials()}
    assert all(t.config["_tensorboard"] is False for t in by.values())
    arms = {(t.config["feedback"]["mode"], t.config["augmentation"]["online_centring"])
            for t in by.values() if t.online_feedback != "none"}
    assert {("decoded", "online"), ("shuffled_online", "online"), ("constant_matched", "online"),
            ("decoded", "all_steps"), ("constant_matched", "all_steps")} <= arms
    drive = (repo_root / "docs" / "results" / "signal" / "matched" / "drive.sh").read_text()
    hashes = dict(re.findall(r"(\w+)=(o[0-9a-f]{6})", drive.split("arm()")[0]))
    script = drive.split("set -- ")[0].split("cd \"$(dirname")[0] + "\n".join(
        line for line in drive.splitlines() if line.startswith(("on=", "arm()", "phase()", "  case", "    a)", "    b)",
                                                                 "    c)", "    d)", "  esac", "}")))
    names = subprocess.run(["bash", "-c", script + "\nfor p in a b c d; do phase $p 2; done"], capture_output=True,
                           text=True, check=True).stdout.split()
    assert len(names) == 14 and len(hashes) == 7
    assert set(names) <= set(by), sorted(set(names) - set(by))


def test_new_settings_at_their_defaults_keep_a_trials_hash_and_a_bad_tensorboard_is_refused():
    spec = _spec({"on": {"condition": "q_augmentation", "labels": "constant", "online_feedback": "decoded"}},
                 closed_loop={"participant": "005"})
    t = spec.trials()[0]
    moved = _spec({"on": {"condition": "q_augmentation", "labels": "constant", "online_feedback": "decoded",
                          "set": {"augmentation.online_centring": "online"}}}, closed_loop={"participant": "005"})
    assert moved.trials()[0].config_hash != t.config_hash
    stripped = dict(t.config, augmentation={k: v for k, v in t.config["augmentation"].items()
                                            if k not in ("online_centring", "online_window_episodes")})
    import dataclasses

    assert dataclasses.replace(t, config=stripped).config_hash == t.config_hash  # as before the settings existed
    with pytest.raises(ConfigError, match="tensorboard must be one of"):
        _spec({"on": {"condition": "baseline"}}, tensorboard="sometimes")
    assert _spec({"on": {"condition": "baseline"}}, tensorboard=False).trials()[0].config["_tensorboard"] is False


def test_a_sweeps_watch_decoder_is_fitted_once_for_the_loops_participant_at_its_delay(small_v3_dataset, tmp_path,
                                                                                     monkeypatch):
    """closed_loop.decoder: watch (issue 41): the calibration-session bundle of the loop's participant, at the
    loop's delay (recorded in the artifact, which the loop checks), made once per sweep directory."""
    import json
    from types import SimpleNamespace

    from neuroloop_nodes.experiments import trial
    from neuroloop_nodes.loop.feedback import check_decoder_delay

    monkeypatch.setattr(trial, "WATCH_EPISODES", 6)
    store = SimpleNamespace(root=tmp_path)
    said = []
    path = trial._watch_decoder(store, small_v3_dataset[0], ("passive", "continuous"),
                                {"haemodynamic_delay_s": 6.0, "participant": "1"}, said.append, 0)
    meta = json.loads(open(path + ".json").read())
    assert meta["delay_s"] == 6.0 and meta["calibration_episodes"] == 6 and "watch_001_delay6" in path
    assert said and "calibration sessions of participant 001" in said[0]
    check_decoder_delay(path, 6.0)
    with pytest.raises(ConfigError, match="delay_s"):
        check_decoder_delay(path, 5.0)
    import neuroloop_nodes.sources.calibration as cal

    monkeypatch.setattr(cal, "fit_watch_bundle", lambda *a, **k: (_ for _ in ()).throw(AssertionError("refitted")))
    assert trial._watch_decoder(store, small_v3_dataset[0], ("passive", "continuous"),
                                {"haemodynamic_delay_s": 6.0, "participant": "001"}, said.append, 0) == path
    # watch_sequence: the sequence decoder of the same sessions (decoders/sequence.py), its own artifact
    monkeypatch.undo()
    monkeypatch.setattr(trial, "WATCH_EPISODES", 6)
    seq = trial._watch_decoder(store, small_v3_dataset[0], ("passive", "continuous"),
                               {"haemodynamic_delay_s": 6.0, "participant": "001"}, said.append, lags=3)
    meta = json.loads(open(seq + ".json").read())
    assert seq != path and "watch_001_delay6_sequence_lag3" in seq
    assert meta["decoder"] == "sequence" and meta["lags"] == 3 and meta["delay_s"] == 6.0
    check_decoder_delay(seq, 6.0)
