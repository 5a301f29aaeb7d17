"""The synthetic generator writes the real layout, says it is synthetic, and loads back consistently."""

import json
import pickle

import numpy as np
import pandas as pd
import pytest

from neuroloop_nodes.data.demonstrations import load_demonstrations
from neuroloop_nodes.data.features import CHANNELS
from neuroloop_nodes.data.labels import Stamping, episode_labels, stamp
from neuroloop_nodes.data.loader import load_dataset
from neuroloop_nodes.data.synthetic import SyntheticConfig
from neuroloop_nodes.decoders.evaluation import dataset_windows
from neuroloop_nodes.configbase import ConfigError


def test_layout_and_synthetic_markers(small_dataset):
    root, meta = small_dataset
    marker = json.loads((root / "SYNTHETIC_DATASET.json").read_text())
    assert marker["synthetic"] is True and "SYNTHETIC" in (root / "README.md").read_text()
    f = sorted((root / "fNIRS" / "FilteredData").glob("*_processed.csv"))
    lab = sorted((root / "fNIRS" / "LabeledData").glob("*_LabeledData.csv"))
    task = sorted((root / "TaskData").glob("*.pickle"))
    assert len(f) == len(lab) == len(task) == 6
    df = pd.read_csv(f[0], index_col=0, dtype={"pid": str})
    assert [c for c in df.columns if c in CHANNELS] == list(CHANNELS)
    assert df["synthetic"].all() and df["pid"].iloc[0] == "001"  # zero-padded, as in the real files
    ldf = pd.read_csv(lab[0], index_col=0, dtype={"pid": str}, nrows=5)
    assert ldf["synthetic"].all() and ldf["pid"].iloc[0] == "1"  # unpadded, as in the real files
    assert "\n" in ldf["states"].iloc[0]  # numpy repr with embedded newlines
    with open(task[0], "rb") as fh:
        raw = pickle.load(fh)
    assert raw["synthetic"] is True and "SYNTHETIC" in raw["notice"] and raw["NumberOfDemos"] >= 1
    # DSphi channels are 10-100x the DSI channels
    assert 5 < df["L_O_DSphi"].std() / df["L_O_DSI"].std() < 100


def test_clock_offsets_recovered(small_dataset):
    root, meta = small_dataset
    ds = load_dataset(root)
    assert ds.synthetic and len(ds.sessions) == 6 and not ds.skipped
    for s in ds.sessions:
        true = meta["clock_offsets_s"][s.key]
        assert s.clock_offset_s == pytest.approx(true, abs=0.1), s.key


def test_demonstrations_match_definitions(small_dataset):
    """Labels re-derived here from the episodes themselves (final object-goal distance, the scripted
    expert's actions), not from the stored success flags: binary = failed, ternary splits the
    failures at the calibrated threshold, which is the median accumulated deviation of the failures."""
    from neuroloop_nodes.data.taskdata import SUCCESS_DISTANCE
    from neuroloop_nodes.sim.expert import action_deviations

    root, meta = small_dataset
    eps = load_demonstrations(root, "passive")
    assert eps and len({e.episode_id for e in eps}) == len(eps)
    thr = meta["ternary_thresholds"]["RW"]
    failed_sums = []
    for e in eps:
        e.validate()
        assert e.source == "demonstration" and e.participant in {"001", "002", "003"}
        assert e.step_times.shape == (e.n_steps,) and np.all(np.diff(e.step_times) > 0)
        failed = np.linalg.norm(e.achieved_goal[-1] - e.desired_goal) >= SUCCESS_DISTANCE
        dev = action_deviations(e.actions, e.obs[:-1], e.desired_goal)
        assert np.all(e.labels["binary"] == int(failed)), e.episode_id  # episode stamping: every step
        if failed:
            failed_sums.append(dev.sum())
            if abs(dev.sum() - thr) > 1e-5 * thr:  # the median episode itself sits on the threshold, and the
                # pickle stores float32 actions: its recomputed sum may land a hair below it
                assert np.all(e.labels["ternary"] == (2 if dev.sum() >= thr else 1)), (e.episode_id, dev.sum(), thr)
        else:
            assert np.all(e.labels["ternary"] == 0)
        assert 0.0 <= e.labels["continuous"].min() and e.labels["continuous"].max() <= 1.0
    assert len(failed_sums) >= 2
    assert thr == pytest.approx(np.median(failed_sums), rel=1e-6)  # the calibration rule, recomputed
    active = load_demonstrations(root, "active")
    assert np.mean([e.labels["binary"][0] for e in active]) > 0.5  # active: mostly not optimal


def test_stamping_rules():
    dev = np.array([0.1, 0.5, 2.0, 0.3, 0.2])
    assert stamp(1, dev, Stamping.EPISODE).tolist() == [1, 1, 1, 1, 1]
    assert stamp(2, dev, Stamping.FROM_PEAK).tolist() == [0, 0, 2, 2, 2]  # the authors' rule
    assert stamp(0, dev, Stamping.FROM_PEAK).tolist() == [0] * 5
    lab = episode_labels(dev, success=False, threshold=3.0)
    assert lab["binary"].tolist() == [1] * 5 and lab["ternary"].tolist() == [2] * 5  # sum 3.1 >= 3.0
    assert episode_labels(dev, success=False, threshold=4.0)["ternary"][0] == 1
    assert episode_labels(dev, success=True, threshold=0.0)["ternary"][0] == 0


def test_windows_never_cross_sessions(small_dataset):
    """Every window's 21 samples are its own session's signal, resampled on the 5.2 Hz grid inside that
    session's recording: recomputed here from the raw samples of the session the window names."""
    ds = load_dataset(small_dataset[0])
    ws = dataset_windows(ds, stride=1)
    assert len(ws) > 100 and ws.features.shape[1] == 48 and ws.samples.shape[1:] == (21, 8)
    by_key = {s.key: s for s in ds.sessions}
    offsets = np.arange(20, -1, -1) / 5.2
    checked = 0
    for i in range(0, len(ws), 7):
        s = by_key[ws.session[i]]
        grid = ws.end_time[i] - offsets
        assert s.times[0] - 1e-6 <= grid[0] and grid[-1] <= s.times[-1] + 1e-6  # inside its own session
        expect = np.column_stack([np.interp(grid, s.times, s.values[:, c]) for c in range(8)])
        np.testing.assert_allclose(ws.samples[i], expect, rtol=1e-4, atol=1e-4)  # grid times: float rounding
        assert ws.participant[i] == s.participant and ws.condition[i] == s.condition
        checked += 1
    assert checked > 20
    # and a window spliced across two sessions would not match: the check can fail
    a, b = ds.sessions[0], ds.sessions[1]
    spliced = np.vstack([ws.samples[ws.session == a.key][0][:10], ws.samples[ws.session == b.key][0][10:]])
    grid = ws.end_time[ws.session == a.key][0] - offsets
    expect = np.column_stack([np.interp(grid, a.times, a.values[:, c]) for c in range(8)])
    assert not np.allclose(spliced, expect)


def test_config_is_strict():
    with pytest.raises(ConfigError, match="label_strenght"):
        SyntheticConfig.from_dict({"label_strenght": 1.0})
    with pytest.raises(ConfigError):
        SyntheticConfig(label_strength=-1.0)


def test_mixed_passive_policy_mixes_within_episodes(tmp_path):
    """The default passive robot follows the paper's description: every episode mixes near-optimal and
    forced suboptimal steps, about half each overall, and outcomes are not two populations."""
    from neuroloop_nodes.data.synthetic import generate_dataset
    from neuroloop_nodes.sim.expert import action_deviations

    assert SyntheticConfig().passive_policy == "mixed"
    meta = generate_dataset(tmp_path, SyntheticConfig.small(n_active=0, n_passive=2, passive_policy="mixed", seed=5))
    assert meta["config"]["passive_policy"] == "mixed"
    eps = load_demonstrations(tmp_path, "passive")
    shares, mixed = [], 0
    for e in eps:
        dev = action_deviations(e.actions, e.obs[:-1], e.desired_goal)
        bad = dev > 0.3  # a forced step is pulled >= 40 % towards a wrong direction; clean steps are ~0.1
        shares.append(bad.mean())
        mixed += bool(bad.any() and (~bad).any())
    assert mixed >= 0.8 * len(eps), (mixed, len(eps))
    assert 0.3 < np.mean(shares) < 0.7, np.mean(shares)
    assert np.std(shares) > 0.1  # the slow level moves the share between episodes
    failed = [int(e.labels["binary"][0]) for e in eps]
    assert 0 < np.mean(failed) < 1


def test_generator_presets_and_errors():
    v1 = SyntheticConfig.v1()
    assert (v1.passive_policy, v1.error_drive, v1.session_minutes_max) == ("bimodal", 0.0, 3.0)
    assert SyntheticConfig.v1(seed=4).seed == 4
    with pytest.raises(ConfigError, match="passive_policy"):
        SyntheticConfig(passive_policy="half")
    with pytest.raises(ConfigError, match="suboptimal_share"):
        SyntheticConfig(suboptimal_share=1.0)
    with pytest.raises(ConfigError, match="error_drive"):
        SyntheticConfig(error_drive=1.5)


def test_generate_cli_rejects_unknown_setting(tmp_path, capsys):
    from neuroloop_nodes.decoders.decoder_cli import main

    assert main(["generate", str(tmp_path / "d"), "--set", "suboptimal_shar=0.4"]) == 2
    err = capsys.readouterr().err
    assert "suboptimal_shar" in err and "suboptimal_share" in err
    assert not (tmp_path / "d").exists()  # nothing written
    assert main(["generate", str(tmp_path / "d"), "--set", "suboptimal_share=2"]) == 2
    assert "suboptimal_share must be in (0, 1), got 2" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()


def _dataset_bytes(root) -> dict:
    """Every file's bytes; the marker without its timings (rollout_seconds, total_seconds)."""
    import json

    out = {}
    for f in sorted(p for p in root.rglob("*") if p.is_file()):
        b = f.read_bytes()
        if f.name == "SYNTHETIC_DATASET.json":
            meta = json.loads(b)
            meta.pop("rollout_seconds"), meta.pop("total_seconds")
            b = json.dumps(meta, sort_keys=True).encode()
        out[str(f.relative_to(root))] = b
    return out


def test_sessions_in_two_processes_write_the_same_bytes(small_v3_dataset, tmp_path):
    """workers=2 splits the sessions over spawned processes; each file (pickles included: a session
    is written where it was rolled out) matches the one-process dataset byte for byte."""
    from neuroloop_nodes.data.synthetic import SyntheticConfig, generate_dataset

    root, _ = small_v3_dataset
    generate_dataset(tmp_path, SyntheticConfig.small(seed=3, response="causal"), workers=2)
    one, two = _dataset_bytes(root), _dataset_bytes(tmp_path)
    assert sorted(one) == sorted(two)
    assert [f for f in one if one[f] != two[f]] == []


def test_a_session_worker_that_fails_says_which_and_why(tmp_path):
    """A worker's exception reaches the caller with its traceback (here: a session's CSV path is a
    directory), not as a hang or a bare broken pipe."""
    from neuroloop_nodes.data.synthetic import SyntheticConfig, generate_dataset

    (tmp_path / "fNIRS" / "FilteredData" / "001_RW_processed.csv").mkdir(parents=True)
    with pytest.raises(RuntimeError, match=r"(?s)synthetic data worker \d failed.*IsADirectoryError.*001_RW_processed"):
        generate_dataset(tmp_path, SyntheticConfig.small(seed=3), workers=2)


def test_generate_takes_every_dataset_setting_as_an_option_over_the_preset(tmp_path, capsys, monkeypatch):
    import dataclasses

    from neuroloop_nodes.decoders import decoder_cli as cli

    text = cli.build_parser()._subparsers._group_actions[0].choices["generate"].format_help()
    for f in dataclasses.fields(SyntheticConfig):  # each field an option, with its own words
        assert f"--{f.name.replace('_', '-')}" in text, f.name
    assert "seconds from a step to the peak" in text
    assert cli.main(["generate", str(tmp_path / "d"), "--stamping", "sideways"]) == 2
    assert "parameter 'stamping' must be episode or from_peak, got 'sideways'" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()
    seen = {}
    meta = {"env_steps": 0, "total_seconds": 0.0, "rollout_seconds": 1.0, "ternary_thresholds": {}}
    monkeypatch.setattr("neuroloop_nodes.data.synthetic.generate_dataset",  # what it would be given, not run
                        lambda out, cfg, **kw: seen.setdefault("cfg", cfg) and meta)
    assert cli.main(["generate", str(tmp_path / "d"), "--preset", "v3", "--label-strength", "2.5"]) == 0
    cfg = seen["cfg"]
    assert cfg.label_strength == 2.5 and cfg.response == SyntheticConfig.v3().response == "causal"
    assert cfg.seed == 0 and cfg.n_passive == SyntheticConfig.v3().n_passive  # the rest as the preset has them
