"""Sweep expansion: counts, names, no duplicates, factors a condition ignores, errors, presets."""

import json

import pytest

from neuroloop_nodes.configbase import ConfigError
from neuroloop_nodes.experiments.sweep_cli import preset_dir
from neuroloop_nodes.experiments.sweep import SweepSpec, applicable_factors, load_sweep, trial_name

BASE = {"total_steps": 1000, "eval": {"every_steps": 500, "n_episodes": 2}}


def spec(studies, seeds=(0, 1), **kw):
    return SweepSpec.from_dict({"name": "t", "seeds": list(seeds), "base": BASE, "studies": studies, **kw})


def configs(trials):
    return [json.dumps(t.config, sort_keys=True) for t in trials]


def test_full_factorial_counts_and_conditions_that_ignore_granularity():
    s = spec({"main": {"condition": ["none", "baseline", "prioritization", "reward", "q_augmentation", "all"],
                       "granularity": ["binary", "ternary", "continuous"],
                       "task": ["passive", "active", "pooled"]}})
    ts = s.trials()
    # none: 1 cell; baseline: 3 tasks; 4 neural conditions x 3 granularities x 3 tasks = 36
    assert len(ts) == (1 + 3 + 36) * 2
    assert sum(t.f["condition"] == "none" for t in ts) == 2
    assert sum(t.f["condition"] == "baseline" for t in ts) == 6
    assert all(t.f["granularity"] is None for t in ts if t.f["condition"] in ("none", "baseline"))
    names = [t.name for t in ts]
    assert len(set(names)) == len(names)
    assert len(set(configs(ts))) == len(ts)


def test_oracle_labels_are_not_multiplied_by_noise_and_baseline_not_by_beta():
    s = spec({"a": {"condition": ["baseline", "q_augmentation"], "labels": ["decoded", "oracle"],
                    "noise_tau": [0.0, 0.2], "beta": [0.5, 1.0]}}, seeds=[0])
    ts = s.trials()
    # baseline: 1; q_aug decoded: 2 noise x 2 beta = 4; q_aug oracle: 2 beta = 2
    assert len(ts) == 7
    oracle = [t for t in ts if t.f["labels"] == "oracle"]
    assert len(oracle) == 2 and all(t.f["noise_tau"] is None for t in oracle)
    assert all(t.config["demos"]["noise_tau"] == 0.0 for t in oracle)


def test_studies_union_is_deduplicated_and_membership_recorded():
    s = spec({"main": {"condition": ["baseline", "q_augmentation"]},
              "noise": {"condition": "q_augmentation", "noise_tau": [0.0, 0.3]},
              "ft": {"condition": ["baseline", "q_augmentation"], "finetune_threshold": [0.0, 0.5]}})
    ts = s.trials()
    # cells: baseline ft0, q ft0 tau0 (shared by all three studies), q tau0.3, baseline ft0.5, q ft0.5
    assert len(ts) == 5 * 2
    shared = [t for t in ts if t.name == "q_augmentation-ternary-passive-tau0-ft0-beta1-s0"][0]
    assert shared.studies == ("main", "noise", "ft")
    assert len(set(configs(ts))) == len(ts)
    assert s.summary()["per_study"] == {"main": 4, "noise": 4, "ft": 8}


def test_names_are_readable_and_stable_when_studies_are_added():
    a = spec({"main": {"condition": ["none", "baseline", "q_augmentation"], "task": ["passive", "active"]}})
    b = spec({"main": {"condition": ["none", "baseline", "q_augmentation"], "task": ["passive", "active"]},
              "more": {"condition": "all", "labels": ["shuffled"], "noise_tau": 0.25}})
    na = {t.name: t.config for t in a.trials()}
    nb = {t.name: t.config for t in b.trials()}
    assert set(na) < set(nb)
    assert all(na[n] == nb[n] for n in na)  # same name, same config
    assert "none-s0" in na and "baseline-active-ft0-s1" in na
    assert "q_augmentation-ternary-active-tau0-ft0-beta1-s0" in na
    assert "all+shuffled-ternary-passive-tau0.25-ft0-beta1-s1" in nb
    assert trial_name(dict(condition="reward", labels="decoded", granularity="binary", task="pooled",
                           noise_tau=0.1, finetune_threshold=0.5, beta=2.0), 7) == "reward-binary-pooled-tau0.1-ft0.5-beta2-s7"


def test_trial_config_carries_the_factors():
    ts = {t.name: t for t in spec({"m": {"condition": ["none", "all"], "granularity": "continuous", "beta": 0.5,
                                         "task": "pooled", "noise_tau": 0.1, "finetune_threshold": 0.2}}).trials()}
    c = ts["all-continuous-pooled-tau0.1-ft0.2-beta0.5-s1"].learner_config("/data/x")
    assert (c.seed, c.augmentation.condition, c.demos.granularity, c.demos.task) == (1, "all", "continuous", "pooled")
    assert (c.demos.noise_tau, c.demos.finetune_threshold, c.demos.dataset_dir) == (0.1, 0.2, "/data/x")
    assert c.augmentation.beta_q == c.augmentation.beta_priority == c.augmentation.beta_reward == 0.5
    n = ts["none-s0"].learner_config("/data/x")
    assert n.augmentation.condition == "none" and n.demos.source == "none"


def test_noise_floor_replicates_use_other_seeds_and_pair_with_base_seed():
    s = spec({"main": {"condition": "baseline", "task": ["passive", "active"]}},
             noise_floor={"condition": "baseline", "task": ["passive"], "replicates": 2, "seed_offset": 100})
    ts = s.trials()
    reps = [t for t in ts if t.replicate]
    assert sorted(t.seed for t in reps) == [100, 101, 200, 201]
    assert sorted(t.base_seed for t in reps) == [0, 0, 1, 1]
    assert {t.name for t in reps} >= {"baseline-passive-ft0-rep1-s100", "baseline-passive-ft0-rep2-s201"}
    assert len(ts) == 4 + 4  # the replicate-0 trials are the main study's
    assert "noise_floor" in [t for t in ts if t.name == "baseline-passive-ft0-s0"][0].studies


def test_set_overrides_make_their_own_trials():
    s = spec({"a": {"condition": "baseline"}, "b": {"condition": "baseline", "set": {"schedule.gradient_steps": 3}}},
             seeds=[0])
    ts = s.trials()
    assert len(ts) == 2 and ts[1].name.startswith("baseline-passive-ft0-o") and ts[1].config["schedule"]["gradient_steps"] == 3


def test_a_study_key_may_be_any_dotted_setting_and_a_factor_its_dotted_key():
    """Issue 38: a sweep factor is an ordinary dotted key. A study's dotted key is a setting as under `set`
    (the same trial, the same name); a list of values is an axis; a factor may be spelt by the key it sets."""
    as_set = spec({"r": {"condition": "baseline", "set": {"schedule.every": 2}}}, seeds=[0]).trials()
    as_key = spec({"r": {"condition": "baseline", "schedule.every": 2}}, seeds=[0]).trials()
    assert [t.name for t in as_key] == [t.name for t in as_set] and configs(as_key) == configs(as_set)
    axis = spec({"r": {"condition": "baseline", "schedule.every": [2, 4]}}, seeds=[0]).trials()
    assert [t.config["schedule"]["every"] for t in axis] == [2, 4] and len({t.name for t in axis}) == 2
    by_factor = spec({"a": {"condition": "q_augmentation", "online_feedback": ["none", "decoded"]}}, seeds=[0]).trials()
    by_key = spec({"a": {"condition": "q_augmentation", "feedback.mode": ["off", "decoded"]}}, seeds=[0]).trials()
    assert [(t.name, t.config_hash) for t in by_key] == [(t.name, t.config_hash) for t in by_factor]
    assert [t.config["feedback"]["mode"] for t in by_key] == ["off", "decoded"]
    off = spec({"a": {"condition": "q_augmentation", "online_feedback": ["off", "decoded"]}}, seeds=[0]).trials()
    assert [t.name for t in off] == [t.name for t in by_factor]  # the factor takes the mode's word for none
    with pytest.raises(ConfigError, match="one factor; give one"):
        spec({"a": {"condition": "baseline", "augmentation.condition": "baseline"}})
    with pytest.raises(ConfigError, match="both in 'set' and as a key"):
        spec({"a": {"condition": "baseline", "schedule.every": 2, "set": {"schedule.every": 4}}})
    with pytest.raises(ConfigError, match="unknown configuration key 'schedule.evry'"):
        spec({"a": {"condition": "baseline", "schedule.evry": 2}}).trials()


def test_a_label_use_may_run_without_demonstrations_but_a_baseline_may_not_lose_them():
    s = spec({"a": {"condition": "label_model", "labels": "constant", "set": {"demos.source": "none"}}}, seeds=[0])
    c = s.trials()[0].learner_config("/data/x")
    assert c.demos.source == "none" and c.augmentation.condition == "label_model" and c.demos.dataset_dir == ""
    with pytest.raises(ConfigError, match=r"may not change 'demos.source'"):
        spec({"a": {"condition": "baseline", "set": {"demos.source": "none"}}}, seeds=[0]).trials()
    with pytest.raises(ConfigError, match=r"may not change 'demos.source'"):
        spec({"a": {"condition": "label_model", "set": {"demos.source": "expert"}}}, seeds=[0]).trials()


@pytest.mark.parametrize("bad, match", [
    ({"studies": {"m": {"conditon": "baseline"}}}, r"studies\.m: unknown key\(s\) \['conditon'\]"),
    ({"studies": {"m": {"condition": "qaug"}}}, r"studies\.m\.condition: must be one of"),
    ({"studies": {"m": {"noise_tau": 1.5}}}, r"noise_tau: must be a number in \[0, 1\]"),
    ({"studies": {"m": {"set": {"seed": 3}}}}, r"may not change 'seed'"),
    ({"studies": {"m": {"set": {"augmentation.condition": "all"}}}}, r"sweep factor"),
    ({"studies": {}}, r"at least one study"),
    ({"studies": {"m": {}}, "base": {"ddpg": {"batch": 3}}}, r"base: .*ddpg\.batch"),
    ({"studies": {"m": {}}, "seeds": [1, 1]}, r"distinct"),
    ({"studies": {"m": {}}, "dataset": {"csv": 1}}, r"exactly one of"),
    ({"studies": {"m": {}}, "extra": 1}, r"unknown key\(s\) \['extra'\]"),
])
def test_bad_sweeps_name_the_key(bad, match):
    with pytest.raises(ConfigError, match=match):
        SweepSpec.from_dict({"name": "t", "base": BASE, **bad})


def test_applicable_factors():
    assert applicable_factors("none") == ("condition",)
    assert applicable_factors("baseline") == ("condition", "task", "finetune_threshold")
    assert "noise_tau" in applicable_factors("reward") and "noise_tau" not in applicable_factors("reward", "oracle")


def test_presets_expand():
    small = load_sweep(preset_dir() / "small.yaml")
    ts = small.trials()
    assert len(ts) == 33 and len({t.name for t in ts}) == 33 and len(set(configs(ts))) == 33
    assert len(small.seeds) == 3
    paper = load_sweep(preset_dir() / "paper.yaml")
    pt = paper.trials()
    assert len(pt) == 485 and len(set(configs(pt))) == len(pt)
    assert paper.base_config().total_steps == 4_300_000
    assert paper.base_config().schedule.updates_per_step(paper.base_config().max_episode_steps) == pytest.approx(0.01)


def test_every_preset_loads_with_unique_names():
    for p in sorted(preset_dir().glob("*.yaml")):
        ts = load_sweep(p).trials()
        assert ts and len({t.name for t in ts}) == len(ts), p.name


def test_a_study_may_use_fewer_seeds():
    s = spec({"main": {"condition": ["baseline", "q_augmentation"]},
              "controls": {"condition": "q_augmentation", "labels": ["oracle", "shuffled"], "seeds": [0]}},
             seeds=(0, 1, 2))
    ts = s.trials()
    by: dict = {}
    for t in ts:
        f = dict(t.factors)
        by.setdefault((f["condition"], f["labels"]), []).append(t.seed)
    assert by[("baseline", None)] == [0, 1, 2] and by[("q_augmentation", "decoded")] == [0, 1, 2]
    assert by[("q_augmentation", "oracle")] == [0] and by[("q_augmentation", "shuffled")] == [0]
    with pytest.raises(ConfigError, match="seeds"):
        spec({"main": {"condition": "baseline", "seeds": []}}).trials()


def test_effect_preset_has_the_issue_conditions():
    eff = load_sweep(preset_dir() / "effect.yaml")
    cells = {(dict(t.factors)["condition"], dict(t.factors)["labels"]) for t in eff.trials()}
    assert cells == {("baseline", None), ("q_augmentation", "decoded"), ("q_augmentation", "oracle"),
                     ("q_augmentation", "shuffled"), ("all", "decoded"), ("none", None)}
    seeds = [t.seed for t in eff.trials() if dict(t.factors)["condition"] == "baseline"]
    assert len(seeds) >= 5


def test_a_sweep_decodes_its_demonstrations_as_its_base_demos_section_says(small_dataset, tmp_path, monkeypatch):
    """base.demos (fitting, decoder, normaliser) reaches the sweep's one decoding per (task, granularity),
    and the cache file says how it was decoded, so a crossfit cache is never read for a calibrated sweep."""
    from neuroloop_nodes.decoders import crossfit
    from neuroloop_nodes.experiments import trial as trial_mod
    from neuroloop_nodes.experiments.store import ResultsStore

    calls = []

    def fake_decode(data_dir, task, gran, **kw):
        calls.append((task, gran, kw["fitting"], kw["decoder"], kw["normaliser"].method))
        return []

    monkeypatch.setattr(crossfit, "decode_demonstrations", fake_decode)
    s = SweepSpec.from_dict({"name": "t", "seeds": [0], "dataset": {"dir": str(small_dataset[0])},
                             "base": {"demos": {"fitting": "calibrated", "decoder": "lda"}},
                             "studies": {"main": {"condition": ["q_augmentation"], "granularity": ["binary"]}}})
    store = ResultsStore(tmp_path)
    paths = trial_mod.prepare_demos(s, store, s.trials(), log=lambda *a: None)
    assert calls == [("passive", "binary", "calibrated", "lda", "none")]
    assert [p.name for p in paths.values()] == ["passive-binary-decode0-calibrated-lda-none.npz"]
    plain = SweepSpec.from_dict({"name": "t", "seeds": [0], "dataset": {"dir": str(small_dataset[0])},
                                 "studies": {"main": {"condition": ["q_augmentation"], "granularity": ["binary"]}}})
    assert trial_mod.demos_file(store, ("passive", "binary"), 0, plain.base_config().demos).name == \
        "passive-binary-decode0.npz"  # the default decoding keeps its old cache name


def test_signal_preset_sweeps_the_update_rate_and_holds_the_controls():
    ts = load_sweep(preset_dir() / "signal.yaml").trials()
    rates: dict = {}
    for t in ts:
        cfg = t.learner_config()
        f = dict(t.factors)
        assert cfg.eval.stop_at_success == 0.9
        u = round(cfg.schedule.updates_per_step(cfg.max_episode_steps), 6)
        rates.setdefault((f["condition"], f["labels"], u), []).append(t.seed)
    for u in (0.01, 0.05, 0.1, 0.2):
        assert len(rates[("baseline", None, u)]) >= 3, u
    assert sorted(rates[("bc", "decoded", 0.1)]) == [1, 2, 3, 4, 5]
    for labels in ("shuffled", "constant", "oracle"):
        assert len(rates[("bc", labels, 0.1)]) == 3
