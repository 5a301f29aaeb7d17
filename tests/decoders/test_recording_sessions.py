"""Issue 37: a lab's own calibration sessions become a decoder. SNIRF files of three montages other
than fNIRS2RL's (haemoglobin in mol/L, optical density, raw intensity), written here with probe
positions and stim, go through ./nl inspect and its map template, leave-one-session-out
evaluation and training; the artifact records its montage, unit and scale; the replay schedule of
another session decodes with it, and refuses a recording of another montage or unit."""

import json

import numpy as np
import pytest
import yaml

from neuroloop_nodes.configbase import ConfigError
from neuroloop_nodes.data.inspect import main as inspect_main
from neuroloop_nodes.decoders import registry
from neuroloop_nodes.decoders.decoder_cli import main as decoders_main
from neuroloop_nodes.decoders.recording_sessions import RecordingLabelsConfig, recording_session_windows
from neuroloop_nodes.sources.files import RecordingError, file_schedule
from tests.sources.snirf_sessions import MONTAGES, write_session


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    """Per montage: two sessions of each of three participants, the third participant's second session
    held out (the one replayed), and the map template ./nl inspect wrote."""
    root = tmp_path_factory.mktemp("recordings")
    out = {}
    for m in MONTAGES:
        files, events = [], {}
        for p in range(3):
            for s in range(2):
                f = root / f"{m}_p{p}_s{s}.snirf"
                events[f.name] = write_session(f, m, seed=10 * p + s + 100 * len(out), subject=f"p{p}")
                files.append(f)
        mp = root / f"map_{m}.yaml"
        assert inspect_main([str(files[0]), "--map-template", str(mp)]) == 0
        out[m] = {"train": files[:-1], "held_out": files[-1], "map": mp, "events": events}
    return out


@pytest.mark.parametrize("montage", list(MONTAGES))
def test_inspect_writes_a_map_with_every_haemoglobin_channel_and_its_hemisphere(sessions, montage, capsys):
    s = sessions[montage]
    doc = yaml.safe_load(s["map"].read_text())
    pairs = MONTAGES[montage]
    assert doc["montage"] == f"{montage}_p0_s0" and len(doc["channels"]) == 2 * pairs
    assert doc["channels"]["L_S1_D1_hbo"] == "S1_D1 hbo" and doc["channels"]["R_S2_D2_hbr"] == "S2_D2 hbr"
    if pairs == 3:
        assert doc["channels"]["M_S3_D3_hbo"] == "S3_D3 hbo"
    assert inspect_main([str(s["held_out"])]) == 0
    text = capsys.readouterr().out
    unit = {"hb": "mol/L", "od": "optical density", "cw": "raw intensity"}[montage]
    assert "SNIRF" in text and "10 Hz" in text and unit in text and "subject p2" in text
    assert "hemisphere L" in text and "source-detector 3.0 cm" in text and "markers (stim): " in text


@pytest.mark.parametrize("montage", list(MONTAGES))
def test_a_montages_sessions_train_a_decoder_that_decodes_a_held_out_session(sessions, montage, tmp_path, capsys):
    s = sessions[montage]
    files = [str(f) for f in s["train"]]
    base = ["--recordings", *files, "--channel-map", str(s["map"]), "--granularity", "binary", "--decoder", "lda",
            "--label-delay-s", "4", "-q"]
    assert decoders_main(["evaluate", *base, "--json", str(tmp_path / "loso.json")]) == 0
    table = json.loads((tmp_path / "loso.json").read_text())["binary"]
    assert table["scheme"] == "loso" and len(table["folds"]) == len(files)
    assert table["pooled"]["f1_macro"] > 0.75, table["pooled"]
    assert decoders_main(["train", *base, "--bundle", "--out", str(tmp_path / "dec")]) == 0
    assert "per-participant bundle" in capsys.readouterr().out
    meta = json.loads((tmp_path / "dec.json").read_text())
    chans = list(yaml.safe_load(s["map"].read_text())["channels"])
    assert meta["montage"] == chans and meta["feature_spec"]["channels"] == chans and meta["input_unit"] == "uM"
    assert set(meta["input_scale"]) == set(chans) and all(v > 0 for v in meta["input_scale"].values())
    dec = registry.load_artifact(tmp_path / "dec")  # another montage's artifact loads with its own spec
    assert dec.feature_spec.channels == tuple(chans)
    # the held-out session, replayed against the decoder it feeds
    sched = file_schedule("snirf", str(s["held_out"]), participant="p2", channel_map=str(s["map"]),
                          decoder_artifact=str(tmp_path / "dec"))
    wins = [e[3] for e in sched.events if e[2] == "window"]
    assert wins and wins[0].spec.channels == tuple(chans)
    X = np.stack([w.features for w in wins])
    end = np.array([w.recording_time for w in wins])
    cls = dec.decode_windows(X, np.full(len(X), "p2"), np.full(len(X), "RW"), end)[0] \
        if hasattr(dec, "decode_windows") else dec.decode_batch(X)[0]
    events = s["events"][s["held_out"].name]
    at = end - 4.0
    lt = np.array([t for t, _ in events])
    i = np.searchsorted(lt, at, side="right") - 1
    ok = (i >= 0) & (at - lt[np.clip(i, 0, None)] <= 2.0)
    truth = np.array([y for _, y in events])[i[ok]]
    acc = np.mean(cls[ok] == truth)
    assert acc > 0.7, acc


def test_recordings_of_another_montage_or_unit_and_unlabelled_ones_are_refused(sessions, tmp_path, capsys):
    hb, od = sessions["hb"], sessions["od"]
    with pytest.raises(RecordingError, match=r"od_p0_s0\.snirf: the channel map .*map_hb\.yaml names channels the file "
                                             r"does not have: \{'M_S3_D3_hbo': 'S3_D3 hbo'"):
        recording_session_windows([hb["train"][0], od["train"][0]], "binary", RecordingLabelsConfig(str(hb["map"])))
    # a decoder trained on the fNIRS2RL device's data meets a recording in uM
    meta = {"feature_spec": {"channels": list(yaml.safe_load(hb["map"].read_text())["channels"]),
                             "stats": ["mean", "std", "slope", "intercept", "skewness", "kurtosis"],
                             "sample_rate_hz": 5.2, "window_samples": 21, "version": 1}}
    from neuroloop_nodes.data.features import FeatureSpec

    meta["feature_spec_id"] = FeatureSpec.from_dict(meta["feature_spec"]).spec_id
    (tmp_path / "old.json").write_text(json.dumps(meta))
    with pytest.raises(RecordingError, match=r"hb_p2_s1\.snirf: holds uM, but the decoder .*old\.json was trained on "
                                             r"fnirs2rl"):
        file_schedule("snirf", str(hb["held_out"]), channel_map=str(hb["map"]), decoder_artifact=str(tmp_path / "old.json"))
    # labels from a CSV beside each recording: a bad row is named
    rec = tmp_path / "x.snirf"
    rec.write_bytes(hb["train"][0].read_bytes())
    (tmp_path / "x.labels.csv").write_text("time,label\n10.0,1\n14.0,maybe\n")
    with pytest.raises(RecordingError, match=r"x\.labels\.csv: row 3, column 'label': expected 0 or 1 \(binary\), got "
                                             r"'maybe'"):
        recording_session_windows([rec], "binary", RecordingLabelsConfig(str(hb["map"]), labels="csv"))
    (tmp_path / "x.labels.csv").write_text("time,label\n10.0,1\n14.0,0\n")
    ws, _ = recording_session_windows([rec], "binary", RecordingLabelsConfig(str(hb["map"]), labels="csv", label_delay_s=4.0))
    assert 0 < len(ws) and set(ws.labels["binary"].tolist()) == {0.0, 1.0}
    with pytest.raises(RecordingError, match=r"x\.snirf: no window has a label"):
        recording_session_windows([rec], "ternary", RecordingLabelsConfig(str(hb["map"]), label_delay_s=300.0))
    assert decoders_main(["evaluate", "--recordings", str(rec), "--channel-map", str(hb["map"]), "-q",
                          "--granularity", "binary"]) == 2
    assert "loso cross-validation needs at least 2 sessions" in capsys.readouterr().err
    assert decoders_main(["evaluate", "--recordings", str(tmp_path / "none.snirf"), "-q"]) == 2
    assert "needs --channel-map" in capsys.readouterr().err
    # the options are the section's fields, checked by it: a bad one is named
    assert decoders_main(["evaluate", "--recordings", str(rec), "--labels", "stim", "-q"]) == 2
    assert "decoders evaluate: parameter 'labels' must be one of ['markers', 'csv'], got 'stim'" in capsys.readouterr().err
    assert decoders_main(["train", "--recordings", str(rec), "--label-delay-s", "-1", "--out", str(tmp_path / "d")]) == 2
    assert "parameter 'label_delay_s' must be in [0, inf], got -1.0" in capsys.readouterr().err


def test_a_renamed_option_is_refused_naming_its_new_name_and_an_old_key_is_read(capsys):
    """Issue 38: one name per setting. --delay-s was the label delay here and the haemodynamic delay in
    calibrate; a command line now refuses it and names the new option, a file's old key is still read."""
    from neuroloop_nodes.sources.calibration import CalibrationConfig, main as calibrate

    with pytest.raises(SystemExit) as exc:
        decoders_main(["train", "--recordings", "x.snirf", "--delay-s", "4", "--out", "d"])
    assert exc.value.code == 2 and "--delay-s is now --label-delay-s" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        calibrate(["dataset", "--out", "x", "--delay-s", "4"])
    assert "--delay-s is now --haemodynamic-delay-s" in capsys.readouterr().err
    assert RecordingLabelsConfig.from_dict({"delay_s": 4.0}).label_delay_s == 4.0
    assert CalibrationConfig.from_dict({"delay_s": 6.0}).haemodynamic_delay_s == 6.0
    with pytest.raises(ConfigError, match="cal.delay_s is cal.haemodynamic_delay_s's old name; give only"):
        CalibrationConfig.from_dict({"delay_s": 6.0, "haemodynamic_delay_s": 6.0}, where="cal")
