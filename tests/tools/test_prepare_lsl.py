"""`NEUROLOOP_SOURCE=lsl ./nl up`'s parameters: config/lsl.yaml merged over loop.yaml, no dead keys."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import yaml

from neuroloop_nodes.configbase import ConfigError
from neuroloop_nodes.tools.prepare import main as prepare, merge_params
from neuroloop_nodes.sources.lsl import PLAYER_PARAMETERS, player_parameters

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "neuroloop_nodes" / "config"


def test_lsl_overlay_fills_the_player_and_keeps_the_rest(small_dataset, tmp_path):
    out = tmp_path / "params.yaml"
    rc = prepare(["--params", str(CONFIG / "loop.yaml"), "--overlay", str(CONFIG / "lsl.yaml"),
                  "--dataset", str(small_dataset[0]), "--decoder", str(tmp_path / "some_decoder"), "--out", str(out)])
    assert rc == 0
    p = yaml.safe_load(out.read_text())
    base = yaml.safe_load((CONFIG / "loop.yaml").read_text())
    replay = p["fnirs_replay"]["ros__parameters"]
    assert replay["source"] == "lsl" and replay["dataset_dir"] == str(small_dataset[0])
    assert replay["participants"] == "001"  # the streamed participant, not loop.yaml's "all"
    assert p["decoder"]["ros__parameters"]["decoder"] == "mlp"  # one model for a live person
    assert replay["decoder_artifact"] == str(tmp_path / "some_decoder")  # the stream is windowed in its montage
    assert p["sim"] == base["sim"]  # the rest kept from loop.yaml
    player = p["lsl_player"]["ros__parameters"]
    assert player["dataset_dir"] == str(small_dataset[0]) and player["participant"] == "001"
    assert p["learner"]["ros__parameters"]["demo_wait_s"] == 0.0
    assert p["learner"]["ros__parameters"]["total_steps"] == base["learner"]["ros__parameters"]["total_steps"]
    # the player reads its section (and the loop-wide interaction_task) from the same file
    got = player_parameters(["--ros-args", "-r", "__node:=lsl_player", "--params-file", str(out)])
    assert got["dataset_dir"] == str(small_dataset[0]) and got["repeat"] == 0 and got["interaction_task"] == "passive"


def _dotted(d: dict, prefix: str = ""):
    """A node's parameter names: its nested sections flattened as ROS sees them (augmentation.beta_q)."""
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _dotted(v, f"{prefix}{k}.")
        else:
            yield prefix + k


def test_lsl_yaml_has_no_dead_keys():
    """Every key config/lsl.yaml sets is a parameter of the node it names."""
    from neuroloop_nodes.nodes.learner_params import LearnerNodeConfig

    pytest.importorskip("rclpy")
    from neuroloop_nodes.nodes.decoder_node import DecoderNodeConfig
    from neuroloop_nodes.nodes.replay_params import FnirsReplayNodeConfig

    overlay = yaml.safe_load((CONFIG / "lsl.yaml").read_text())
    loop_wide = set(yaml.safe_load((CONFIG / "loop.yaml").read_text())["/**"]["ros__parameters"])
    fields = {"/**": loop_wide, "fnirs_replay": {f.name for f in dataclasses.fields(FnirsReplayNodeConfig)},
              "learner": set(_dotted(LearnerNodeConfig().to_dict())), "lsl_player": set(PLAYER_PARAMETERS),
              "decoder": {f.name for f in dataclasses.fields(DecoderNodeConfig)}}
    for node, section in overlay.items():
        keys = set(section["ros__parameters"])
        assert keys <= fields[node], (node, keys - fields[node])


def test_player_parameters_name_what_is_wrong(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump({"lsl_player": {"ros__parameters": {"rate": 2.0}}}))
    with pytest.raises(SystemExit, match="unknown parameter 'rate'"):
        player_parameters(["--ros-args", "--params-file", str(f)])
    with pytest.raises(SystemExit, match="parameter 'burst' must be int"):
        player_parameters(["--ros-args", "-p", "burst:=many"])
    assert merge_params({"a": {"ros__parameters": {"x": 1, "y": 2}}}, {"a": {"ros__parameters": {"y": 3}}, "b": {}}) \
        == {"a": {"ros__parameters": {"x": 1, "y": 3}}, "b": {"ros__parameters": {}}}


def test_default_run_gets_a_per_participant_decoder(small_dataset, tmp_path, capsys):
    """loop.yaml's decoder is a per-participant bundle; prepare reads its decoder_params."""
    from neuroloop_nodes.decoders.per_participant import PerParticipantDecoder
    from neuroloop_nodes.decoders.registry import load_artifact

    overlay = tmp_path / "lda.yaml"
    overlay.write_text(yaml.safe_dump({"decoder": {"ros__parameters": {"decoder_params": "fitting=crossfit,member_decoder=lda"}}}))
    out = tmp_path / "params.yaml"
    assert prepare(["--params", str(CONFIG / "loop.yaml"), "--overlay", str(overlay), "--dataset", str(small_dataset[0]),
                    "--work", str(tmp_path / "work"), "--out", str(out)]) == 0
    p = yaml.safe_load(out.read_text())
    assert p["fnirs_replay"]["ros__parameters"]["participants"] == "all"
    bundle = load_artifact(p["decoder"]["ros__parameters"]["artifact"])
    assert isinstance(bundle, PerParticipantDecoder) and bundle.fitting == "crossfit"
    assert bundle.everyone.name == "lda" and sorted(bundle.members) == ["001", "002", "003"]
    # cached: a second run reuses the artifact (its name has no dot for the suffix rule to eat)
    model = Path(p["decoder"]["ros__parameters"]["artifact"] + ".skops")
    before = model.stat().st_mtime_ns
    assert prepare(["--params", str(CONFIG / "loop.yaml"), "--overlay", str(overlay), "--dataset", str(small_dataset[0]),
                    "--work", str(tmp_path / "work"), "--out", str(out)]) == 0
    assert model.stat().st_mtime_ns == before
    overlay.write_text(yaml.safe_dump({"decoder": {"ros__parameters": {"decoder_params": "fitting=in_sample"}}}))
    assert prepare(["--params", str(CONFIG / "loop.yaml"), "--overlay", str(overlay), "--dataset", str(small_dataset[0]),
                    "--work", str(tmp_path / "work"), "--out", str(out)]) == 2
    overlay.write_text(yaml.safe_dump({"decoder": {"ros__parameters": {"decoder_params": "online_decoder=lstm"}}}))
    assert prepare(["--params", str(CONFIG / "loop.yaml"), "--overlay", str(overlay), "--dataset", str(small_dataset[0]),
                    "--work", str(tmp_path / "work"), "--out", str(out)]) == 2
    assert "parameter 'decoder_params.online_decoder' must be one of ['bundle', 'sequence'], got 'lstm'" \
        in capsys.readouterr().err


@pytest.mark.parametrize("participant_model,name,preset", [("recorded", "synthetic", "__init__"),
                                                            ("causal", "synthetic_v3", "v3")])
def test_an_old_default_dataset_is_kept_aside_and_caches_follow_the_contents(small_dataset, tmp_path, monkeypatch,
                                                                             participant_model, name, preset):
    """A default dataset made by an older generator configuration is moved aside (not deleted) and the
    current default is generated (generator v2, or v3 for the causal participant); decoders are cached
    under the dataset's contents, so the new data never reuses the old data's decoder."""
    import json
    import shutil

    import neuroloop_nodes.data.synthetic as synthetic
    from neuroloop_nodes.data.loader import SYNTHETIC_MARKER, dataset_fingerprint

    work = tmp_path / "work"
    old = work / name
    shutil.copytree(small_dataset[0], old)
    marker = json.loads((old / SYNTHETIC_MARKER).read_text())
    marker["config"] = synthetic.SyntheticConfig.v1().to_dict()
    (old / SYNTHETIC_MARKER).write_text(json.dumps(marker))
    old_fp = dataset_fingerprint(old)
    made = []

    def fake_generate(out, cfg, progress=False, workers=1):  # the small set stands in for a few minutes of generation
        shutil.copytree(small_dataset[0], out)
        m = json.loads((Path(out) / SYNTHETIC_MARKER).read_text())
        m["config"] = cfg.to_dict()
        (Path(out) / SYNTHETIC_MARKER).write_text(json.dumps(m))
        made.append(cfg)

    monkeypatch.setattr(synthetic, "generate_dataset", fake_generate)
    overlay = tmp_path / "lda.yaml"
    overlay.write_text(yaml.safe_dump({"decoder": {"ros__parameters": {"decoder_params": "fitting=crossfit,member_decoder=lda"}},
                                       "fnirs_replay": {"ros__parameters": {"participant_model": participant_model}}}))
    out = tmp_path / "params.yaml"
    assert prepare(["--params", str(CONFIG / "loop.yaml"), "--overlay", str(overlay), "--work", str(work),
                    "--out", str(out)]) == 0
    want = synthetic.SyntheticConfig() if preset == "__init__" else getattr(synthetic.SyntheticConfig, preset)()
    assert made == [want]
    assert (work / f"{name}.old-{old_fp}" / SYNTHETIC_MARKER).is_file()  # kept, not deleted
    assert [p.name for p in work.iterdir() if p.name.startswith("synthetic") and ".old-" not in p.name] == [name]
    new_fp = dataset_fingerprint(old)
    assert new_fp != old_fp
    artifact = yaml.safe_load(out.read_text())["decoder"]["ros__parameters"]["artifact"]
    assert f"{name}-{new_fp[:8]}_" in Path(artifact).name
    # the current default is left alone on the next run
    assert prepare(["--params", str(CONFIG / "loop.yaml"), "--overlay", str(overlay), "--work", str(work),
                    "--out", str(out)]) == 0
    assert len(made) == 1 and len(list(work.glob(f"{name}.old-*"))) == 1


def test_the_default_run_is_the_closed_loop_on_generator_v3(small_v3_dataset, tmp_path):
    """loop.yaml's default: the causal participant 005, continuous feedback applied online; without
    --dataset, prepare makes (or reuses) generator v3's data, never v2's, for it."""
    import json

    from neuroloop_nodes.data.loader import SYNTHETIC_MARKER
    from neuroloop_nodes.tools.prepare import main as prepare

    base = yaml.safe_load((CONFIG / "loop.yaml").read_text())
    replay, learner = base["fnirs_replay"]["ros__parameters"], base["learner"]["ros__parameters"]
    assert replay["participant_model"] == "causal" and replay["participant"] == "005"
    assert base["/**"]["ros__parameters"]["granularity"] == "continuous"
    assert base["/**"]["ros__parameters"]["feedback.mode"] == "decoded" and learner["feedback.credit"] == "response"
    assert learner["augmentation.online_centre"] is True and learner["augmentation.q_bonus_on_relabelled"] is False
    # a v3 dataset where prepare looks for one (a small one here: generating the full set takes minutes)
    import shutil

    work = tmp_path / "work"
    shutil.copytree(small_v3_dataset[0], work / "synthetic_v3")
    made = json.loads((work / "synthetic_v3" / SYNTHETIC_MARKER).read_text())
    from neuroloop_nodes.data.synthetic import SyntheticConfig

    made["config"] = SyntheticConfig.v3().to_dict()  # as the default generator v3 would have written it
    (work / "synthetic_v3" / SYNTHETIC_MARKER).write_text(json.dumps(made))
    out = tmp_path / "params.yaml"
    overlay = tmp_path / "small.yaml"  # the small set's participants; a shorter calibration session
    overlay.write_text(yaml.safe_dump({"fnirs_replay": {"ros__parameters": {"participant": "002"}}, "decoder": {
        "ros__parameters": {"decoder_params": {"calibration_episodes": 40}}}}))  # merged into loop.yaml's keys
    assert prepare(["--params", str(CONFIG / "loop.yaml"), "--overlay", str(overlay), "--work", str(work),
                    "--out", str(out)]) == 0
    p = yaml.safe_load(out.read_text())
    assert p["fnirs_replay"]["ros__parameters"]["dataset_dir"] == str(work / "synthetic_v3")
    assert not (work / "synthetic").exists()
    artifact = p["decoder"]["ros__parameters"]["artifact"]
    assert "_passive_continuous_calibrated30pct_lda_per_participant" in artifact
    from neuroloop_nodes.decoders.registry import load_artifact
    from neuroloop_nodes.decoders.routed import RoutedDecoder

    # recorded windows to the calibrated bundle, the participant's to its calibration-session sequence decoder
    routed = load_artifact(artifact)
    assert p["decoder"]["ros__parameters"]["decoder"] == "routed" and isinstance(routed, RoutedDecoder)
    assert routed.recorded.fitting == "calibrated" and routed.online.trained_on == ["002"] and routed.online.lags == 3
    # a sequence decoder saved only in part (Ctrl-C between its two files) is fitted again, not loaded
    seq_meta = Path(routed.online_path).with_suffix(".json")
    seq_meta.unlink()
    assert prepare(["--params", str(CONFIG / "loop.yaml"), "--overlay", str(overlay), "--work", str(work),
                    "--out", str(out)]) == 0 and seq_meta.exists()


def test_a_labs_own_recording_streams_into_its_decoder(tmp_path, capsys):
    """Issue 37: NEUROLOOP_SOURCE=lsl NEUROLOOP_RECORDING=s.snirf NEUROLOOP_CHANNEL_MAP=map.yaml
    NEUROLOOP_DECODER=dec ./nl up: the player streams the recording through its map, the replay windows
    it in the decoder's montage, the decoder's name and granularity come from its artifact; no dataset."""
    import json

    rec, cmap, dec = tmp_path / "s.snirf", tmp_path / "map.yaml", tmp_path / "dec"
    rec.write_bytes(b"")
    cmap.write_text("channels: {a: S1_D1 hbo}\n")
    (tmp_path / "dec.json").write_text(json.dumps({"decoder": "lda", "granularity": "ternary"}))
    out = tmp_path / "params.yaml"
    args = ["--params", str(CONFIG / "loop.yaml"), "--overlay", str(CONFIG / "lsl.yaml"), "--recording", str(rec),
            "--channel-map", str(cmap), "--decoder", str(dec), "--out", str(out), "--work", str(tmp_path / "work")]
    assert prepare(args) == 0
    p = yaml.safe_load(out.read_text())
    assert p["lsl_player"]["ros__parameters"]["dataset_dir"] == str(rec)
    assert p["lsl_player"]["ros__parameters"]["channel_map"] == str(cmap)
    assert p["fnirs_replay"]["ros__parameters"]["decoder_artifact"] == str(dec)
    assert p["decoder"]["ros__parameters"]["decoder"] == "lda" and p["decoder"]["ros__parameters"]["artifact"] == str(dec)
    assert p["/**"]["ros__parameters"]["granularity"] == "ternary"
    assert not (tmp_path / "work").exists()  # no dataset generated for a live stream
    assert prepare([a for a in args if a not in ("--overlay", str(CONFIG / "lsl.yaml"))]) == 2
    assert "NEUROLOOP_SOURCE=lsl" in capsys.readouterr().err
    assert prepare(args[:6] + ["--out", str(out)]) == 2
    assert "needs NEUROLOOP_DECODER" in capsys.readouterr().err


def test_lsl_play_takes_the_players_parameters_by_their_names(capsys):
    """Issue 38: `./nl lsl play`'s options are generated from the player's one section, so a setting has
    the same name and default as a command-line option and as the lsl_player node's parameter."""
    from neuroloop_nodes.sources import lsl

    with pytest.raises(SystemExit):
        lsl._main(["play", "--help"])
    out = capsys.readouterr().out
    for name, (_, default, _) in PLAYER_PARAMETERS.items():
        if name != "dataset_dir":
            assert f"--{name.replace('_', '-')}" in out and f"(default: {default})" in out, name
    assert lsl._main(["play", "nowhere", "--rate-factor", "0"]) == 2
    assert "lsl_player.rate_factor" in capsys.readouterr().err


@pytest.mark.parametrize("node, key, value, msg", [
    ("learner", "online_feedback", True, "learner.online_feedback is now feedback.mode"),
    ("fnirs_replay", "simulated_participant", False, "fnirs_replay.simulated_participant is now feedback.mode"),
    ("learner", "online_credit", "response", "learner.online_credit is now feedback.credit"),
    ("learner", "feedback.mode", "off", "learner.feedback.mode: feedback.mode is loop-wide"),
    ("/**", "feedback.mode", False, "quote it"),  # YAML's unquoted off
    ("/**", "feedback.mode", "psychic", "parameter 'feedback.mode' must be one of"),
])
def test_the_graphs_feedback_is_one_loop_wide_setting(tmp_path, capsys, node, key, value, msg):
    """Issue 38: online feedback is feedback.mode in /** (the replay's participant and the learner read it);
    an old per-node key, or the mode in one node's section, is named before anything runs."""
    overlay = tmp_path / "overlay.yaml"
    overlay.write_text(yaml.safe_dump({node: {"ros__parameters": {key: value}}}))
    assert prepare(["--params", str(CONFIG / "loop.yaml"), "--overlay", str(overlay), "--work", str(tmp_path / "w"),
                    "--out", str(tmp_path / "p.yaml")]) == 2
    assert msg in capsys.readouterr().err
    assert not (tmp_path / "w").exists() and not (tmp_path / "p.yaml").exists()  # nothing generated or written


def test_the_replay_watches_only_with_feedback_and_a_source_that_can():
    from neuroloop_nodes.nodes.replay_params import FnirsReplayNodeConfig

    assert FnirsReplayNodeConfig.from_dict({"feedback": {"mode": "decoded"}}).simulated_participant
    assert not FnirsReplayNodeConfig.from_dict({"feedback": {"mode": "off"}}).simulated_participant
    live = FnirsReplayNodeConfig.from_dict({"source": "lsl", "feedback": {"mode": "decoded"}})
    assert not live.simulated_participant  # a live stream's windows are about the online steps already
    with pytest.raises(ConfigError, match="source bag sends no window"):
        FnirsReplayNodeConfig.from_dict({"source": "bag", "feedback": {"mode": "decoded"}})
