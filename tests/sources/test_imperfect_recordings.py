"""Issue 37: real recordings are imperfect. NaN and flat stretches become gaps named per channel (no
window spans one) instead of refusing the file; a malformed SNIRF field is named with what was
expected, never a library's internals; an XDF stream without labels asks for a channel map; a
channel map's names are the montage; a recording in another unit or scale than its decoder's is
refused naming the channel and both units."""

import json

import h5py
import numpy as np
import pytest
import yaml

from neuroloop_nodes.data.features import DEFAULT_SPEC
from neuroloop_nodes.sources.files import RecordingError, file_schedule, read_snirf, read_xdf, recording_windows
from neuroloop_nodes.data.montage import read_channel_map
from tests.sources.test_files import PAIRS, _write_snirf
from tests.sources.xdf_writer import write_xdf

CH = list(DEFAULT_SPEC.channels)
RATE = DEFAULT_SPEC.sample_rate_hz


def _signal(n, c=len(CH), seed=0):
    t = np.arange(n) / RATE
    rng = np.random.default_rng(seed)
    return t, np.column_stack([np.sin(2 * np.pi * 0.05 * t + k) + 0.1 * rng.standard_normal(n) for k in range(c)])


@pytest.fixture()
def channel_map(tmp_path):
    p = tmp_path / "map.yaml"
    p.write_text(yaml.safe_dump({"channels": {c: f"{pair} {kind}" for c, (pair, kind) in PAIRS.items()}}))
    return p


def test_nan_and_flat_stretches_in_an_xdf_become_named_gaps(tmp_path):
    t, v = _signal(600)
    v[100:103, 2] = np.nan  # three NaN samples in one channel refused the whole file before
    v[300:320, 5] = v[300, 5]  # a stuck channel: 20 identical samples (3.7 s)
    write_xdf(tmp_path / "s.xdf", [{"name": "Imagent", "type": "NIRS", "labels": CH, "times": t, "values": v}])
    rec = read_xdf(tmp_path / "s.xdf")
    kinds = {(s.channel, s.kind, s.samples) for s in rec.stretches}
    assert kinds == {(CH[2], "NaN", 3), (CH[5], "flat", 20)}
    assert rec.bad[100:103].all() and rec.bad[300:320].all() and rec.bad.sum() == 23
    note = rec.notes[-1]
    assert f"channel {CH[2]}: 1 NaN stretch(es): NaN 19.2-19.6 s (3 samples)" in note
    assert f"channel {CH[5]}: 1 flat stretch(es)" in note and "no window spans one" in note
    ws = recording_windows(rec)
    assert len(ws) > 0 and np.isfinite(ws.features).all()
    span = DEFAULT_SPEC.window_seconds
    for s in rec.stretches:  # no window's span touches a bad stretch
        starts = ws.end_time - span
        assert not np.any((ws.end_time >= s.start_s) & (starts <= s.end_s))
    logged = []
    sched = file_schedule("xdf", str(tmp_path / "s.xdf"), log=logged.append)
    assert sched.n_windows == len(ws) and any("bad stretch" in line for line in logged)


def test_a_nan_stretch_in_a_snirf_file_is_named_by_the_files_channel_at_its_own_time(tmp_path, channel_map):
    # at twice the decoder's rate, so the resampler would smear a NaN over the whole channel
    t, v = _signal(1200)
    t = t / 2
    v = v * 1e-6
    v[400:404, 0] = np.nan
    _write_snirf(tmp_path / "s.snirf", t, v)
    rec = read_snirf(tmp_path / "s.snirf", channel_map)
    assert np.isfinite(rec.values).all()  # filled; the span is a gap instead
    (s,) = rec.stretches
    assert s.kind == "NaN" and s.channel == "S1_D1 hbo" and s.samples == 4
    assert s.start_s == pytest.approx(t[400]) and s.end_s == pytest.approx(t[403])
    gap_times = rec.times[rec.bad]
    assert gap_times.min() >= t[400] - 0.6 and gap_times.max() <= t[403] + 0.6 and 2 <= rec.bad.sum() <= 8
    assert len(recording_windows(rec)) > 0


def _edit(src, dst, fn):
    dst.write_bytes(src.read_bytes())
    with h5py.File(dst, "a") as f:
        fn(f)
    return dst


@pytest.mark.parametrize("case, edit, message", [
    ("no time", lambda f: f.__delitem__("nirs/data1/time"), r"/nirs/data1/time is missing"),
    ("no wavelengths", lambda f: f.__delitem__("nirs/probe/wavelengths"),
     r"/nirs/probe/wavelengths is missing or empty \(the probe's wavelengths in nm"),
    ("3-D data", lambda f: (f.__delitem__("nirs/data1/dataTimeSeries"),
                            f.create_dataset("nirs/data1/dataTimeSeries", data=np.zeros((150, 8, 2)))),
     r"dataTimeSeries must be 2-D \(samples x channels\), has shape \(150, 8, 2\)"),
    ("1-D data", lambda f: (f.__delitem__("nirs/data1/dataTimeSeries"),
                            f.create_dataset("nirs/data1/dataTimeSeries", data=np.zeros(150))),
     r"dataTimeSeries must be 2-D .*has shape \(150,\)"),
    ("transposed", lambda f: (f.__delitem__("nirs/data1/dataTimeSeries"),
                              f.create_dataset("nirs/data1/dataTimeSeries", data=np.zeros((8, 150)))),
     r"dataTimeSeries looks transposed: shape \(8, 150\)"),
    ("duplicated timestamp", lambda f: f["nirs/data1/time"].__setitem__(slice(41, 42), f["nirs/data1/time"][40]),
     r"/nirs/data1/time must increase: sample 41 at .* is not after sample 40 .*duplicated"),
    ("short time", lambda f: (f.__delitem__("nirs/data1/time"),
                              f.create_dataset("nirs/data1/time", data=np.arange(100) / RATE)),
     r"/nirs/data1/time has 100 entries, /nirs/data1/dataTimeSeries has 150 samples"),
    ("measurement list", lambda f: f.__delitem__("nirs/data1/measurementList8"),
     r"measurementList describes 7 channels, dataTimeSeries has 8 columns"),
])
def test_a_malformed_snirf_field_is_named_with_what_was_expected(tmp_path, channel_map, case, edit, message):
    t, v = _signal(150)
    good = tmp_path / "good.snirf"
    _write_snirf(good, t, v * 1e-6)
    bad = _edit(good, tmp_path / "bad.snirf", edit)
    with pytest.raises(RecordingError, match=r"bad\.snirf: SNIRF field .*" + message):
        read_snirf(bad, channel_map)


def test_an_unlabelled_xdf_stream_asks_for_a_map_and_plays_through_one_by_index(tmp_path):
    t, v = _signal(300, 4)
    write_xdf(tmp_path / "u.xdf", [{"name": "NIRSport", "type": "NIRS", "labels": None, "times": t, "values": v}])
    with pytest.raises(RecordingError, match=r"u\.xdf: stream 'NIRSport' has no channel labels .*parameter 'channel_map'"
                                             r".*indices, 0-based"):
        read_xdf(tmp_path / "u.xdf")
    m = tmp_path / "m.yaml"
    m.write_text("montage: forehead4\nchannels:\n  left_hbo: 0\n  left_hbr: 1\n  right_hbo: 3\n  right_hbr: 2\n")
    rec = read_xdf(tmp_path / "u.xdf", channel_map=read_channel_map(m))
    assert rec.channels == ("left_hbo", "left_hbr", "right_hbo", "right_hbr")
    np.testing.assert_allclose(rec.values, v[:, [0, 1, 3, 2]])
    ws = recording_windows(rec)
    assert ws.features.shape[1] == 4 * len(DEFAULT_SPEC.stats) and ws.spec.channels == rec.channels
    m.write_text("channels:\n  left_hbo: 0\n  left_hbr: 7\n")
    with pytest.raises(RecordingError, match=r"names channels stream 'NIRSport' does not have: \{'left_hbr': 7\}; it "
                                             r"has 4 unlabelled channels \(indices 0-3\)"):
        read_xdf(tmp_path / "u.xdf", channel_map=read_channel_map(m))


def test_a_recording_in_another_unit_or_scale_than_its_decoder_is_refused(tmp_path, channel_map):
    t, v = _signal(400)
    _write_snirf(tmp_path / "s.snirf", t, v * 1e-6)  # about 1 uM after conversion
    art = tmp_path / "dec.json"
    meta = {"feature_spec": DEFAULT_SPEC.to_dict(), "feature_spec_id": DEFAULT_SPEC.spec_id, "input_unit": "uM",
            "input_scale": {c: 1.0 for c in CH}}
    art.write_text(json.dumps(meta))
    sched = file_schedule("snirf", str(tmp_path / "s.snirf"), channel_map=str(channel_map), decoder_artifact=str(art))
    assert sched.n_windows > 0
    meta["input_scale"][CH[3]] = 1e-6  # trained on mol/L values
    art.write_text(json.dumps(meta))
    with pytest.raises(RecordingError, match=rf"s\.snirf: channel '{CH[3]}' has median \|x\| .* uM, .*x the 1e-06 uM "
                                             r"the decoder .*dec\.json was trained on: another unit\?"):
        file_schedule("snirf", str(tmp_path / "s.snirf"), channel_map=str(channel_map), decoder_artifact=str(art))
    del meta["input_unit"], meta["input_scale"]  # an fNIRS2RL decoder (artifacts before units were recorded)
    art.write_text(json.dumps(meta))
    with pytest.raises(RecordingError, match=r"s\.snirf: holds uM, but the decoder .*dec\.json was trained on fnirs2rl"):
        file_schedule("snirf", str(tmp_path / "s.snirf"), channel_map=str(channel_map), decoder_artifact=str(art))
    other = dict(meta, feature_spec=dict(DEFAULT_SPEC.to_dict(), channels=["a", "b"]))
    from neuroloop_nodes.data.features import FeatureSpec

    other["feature_spec_id"] = FeatureSpec(channels=("a", "b")).spec_id
    art.write_text(json.dumps(other))
    with pytest.raises(RecordingError, match=r"s\.snirf: its montage is \['L_O_DSI', .*trained on \['a', 'b'\]"):
        file_schedule("snirf", str(tmp_path / "s.snirf"), channel_map=str(channel_map), decoder_artifact=str(art))


def test_the_example_channel_map_is_refused_as_it_is(tmp_path):
    """Issue 37: the example map's placeholder names (S1_D1 ... S4_D4) matched two real files by accident,
    which then replayed channels nobody chose."""
    from pathlib import Path

    example = Path(__file__).resolve().parents[2] / "neuroloop_nodes/config/snirf_channels.example.yaml"
    with pytest.raises(RecordingError, match=r"snirf_channels\.example\.yaml is the example channel map: .*--map-template"
                                             r".*delete its line 'example: true'"):
        read_channel_map(example)
    edited = yaml.safe_load(example.read_text())
    del edited["example"]
    (tmp_path / "mine.yaml").write_text(yaml.safe_dump(edited))
    assert read_channel_map(tmp_path / "mine.yaml").spec == DEFAULT_SPEC  # the copy: the fNIRS2RL montage, on purpose
