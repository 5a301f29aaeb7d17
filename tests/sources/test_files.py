"""XDF and SNIRF recordings replay as the CSV path does: files written here from the synthetic dataset
(XDF with the minimal writer beside this test, SNIRF with the snirf package) give the same windows as
the FilteredData CSVs' samples, markers become task events, and every error names the file."""

import re

import numpy as np
import pytest
import yaml

from neuroloop_nodes.data.features import DEFAULT_SPEC, make_windows, uniform_grid
from neuroloop_nodes.data.loader import load_dataset
from neuroloop_nodes.sources.files import RecordingError, file_schedule, read_channel_map, read_snirf, read_xdf
from tests.sources.xdf_writer import write_xdf

CH = list(DEFAULT_SPEC.channels)


@pytest.fixture(scope="module")
def session(small_dataset):
    ds = load_dataset(small_dataset[0], "passive")
    return ds.sessions[0]


def _xdf(path, times, values, labels=CH, offset=0.0, markers=None):
    streams = [{"name": "Imagent", "type": "NIRS", "labels": labels, "times": times, "values": values,
                "clock_offset": offset}]
    if markers:
        streams.append({"name": "TaskMarkers", "type": "Markers", "times": [t for t, _ in markers],
                        "values": [m for _, m in markers], "clock_offset": offset})
    write_xdf(path, streams)


def test_xdf_windows_equal_the_csv_windows_of_the_same_samples(session, tmp_path):
    off = 12.5  # the recorder's clock minus the device's: pyxdf adds it from the clock-offset chunks
    t0 = float(session.times[0])
    _xdf(tmp_path / "s.xdf", session.times, session.values, offset=off,
         markers=[(t0 + 30.0, "episode 1 start"), (t0 + 45.5, "grasp")])
    rec = read_xdf(tmp_path / "s.xdf")
    np.testing.assert_allclose(rec.times, session.times + off, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(rec.values, session.values)
    xdf_w = make_windows(rec.times, rec.values, stride=1)
    csv_w = make_windows(session.times, session.values, stride=1)
    assert len(xdf_w) == len(csv_w) > 0
    np.testing.assert_allclose(xdf_w.features, csv_w.features, rtol=1e-6, atol=1e-9)
    assert [m for _, m in rec.markers] == ["episode 1 start", "grasp"]
    np.testing.assert_allclose([t for t, _ in rec.markers], [t0 + 30.0 + off, t0 + 45.5 + off], atol=1e-6)
    sched = file_schedule("xdf", str(tmp_path / "s.xdf"), participant="007")
    kinds = [e[2] for e in sched.events]
    assert kinds.count("window") == len(csv_w) and kinds.count("marker") == 2
    w = next(e[3] for e in sched.events if e[2] == "window")
    assert w.participant == "007" and w.kind == "recording"
    marker_times = [e[0] for e in sched.events if e[2] == "marker"]
    first_end = float(xdf_w.end_time[0])
    np.testing.assert_allclose(marker_times, [t0 + 30.0 + off - first_end, t0 + 45.5 + off - first_end], atol=1e-6)


def test_xdf_channel_errors_name_the_file_and_the_channels(session, tmp_path):
    labels = CH[:-1] + ["R_D_XYZ"]
    _xdf(tmp_path / "bad.xdf", session.times[:50], session.values[:50], labels=labels)
    with pytest.raises(RecordingError, match=r"bad\.xdf: stream 'Imagent' has channels .*missing \['R_D_DSphi'\]; "
                                             r"extra \['R_D_XYZ'\]"):
        read_xdf(tmp_path / "bad.xdf")
    write_xdf(tmp_path / "none.xdf", [{"name": "EEG", "type": "EEG", "labels": ["Cz"], "times": [1.0, 2.0],
                                       "values": [[0.0], [1.0]]}])
    with pytest.raises(RecordingError, match=r"none\.xdf: expected one stream of type 'NIRS', found 0; streams: "
                                             r"\['EEG \(EEG\)'\]"):
        read_xdf(tmp_path / "none.xdf")
    (tmp_path / "junk.xdf").write_bytes(b"XDF:\x01\x02garbage")
    with pytest.raises(RecordingError, match=r"junk\.xdf: (not a readable XDF file|expected one stream .* found 0)"):
        read_xdf(tmp_path / "junk.xdf")
    with pytest.raises(RecordingError, match=r"XDF file not found: .*nowhere\.xdf"):
        read_xdf(tmp_path / "nowhere.xdf")


# --------------------------------------------------------------------------------------- SNIRF
PAIRS = {"L_O_DSI": ("S1_D1", "hbo"), "L_D_DSI": ("S1_D1", "hbr"), "L_O_DSphi": ("S2_D2", "hbo"),
         "L_D_DSphi": ("S2_D2", "hbr"), "R_O_DSI": ("S3_D3", "hbo"), "R_D_DSI": ("S3_D3", "hbr"),
         "R_O_DSphi": ("S4_D4", "hbo"), "R_D_DSphi": ("S4_D4", "hbr")}


def _write_snirf(path, times, values):
    """Processed haemoglobin (SNIRF dataType 99999, labels HbO / HbR), one source-detector pair per
    side and measure, as the snirf package (the format's reference library) writes it."""
    import snirf

    with snirf.Snirf(str(path), "w") as f:
        f.nirs.appendGroup()
        n = f.nirs[0]
        n.metaDataTags.SubjectID = "007"
        n.metaDataTags.MeasurementDate = "2026-12-19"
        n.metaDataTags.MeasurementTime = "12:00:00"
        n.metaDataTags.LengthUnit = "m"
        n.metaDataTags.TimeUnit = "s"
        n.metaDataTags.FrequencyUnit = "Hz"
        n.data.appendGroup()
        d = n.data[0]
        d.time = np.asarray(times, np.float64)
        d.dataTimeSeries = np.asarray(values, np.float64)
        for k, c in enumerate(CH):
            pair, kind = PAIRS[c]
            s = int(pair.split("_")[0][1:])
            d.measurementList.appendGroup()
            ml = d.measurementList[k]
            ml.sourceIndex, ml.detectorIndex, ml.wavelengthIndex = s, s, 1
            ml.dataType, ml.dataTypeLabel, ml.dataTypeIndex = 99999, "HbO" if kind == "hbo" else "HbR", 1
            ml.dataUnit = "M"
        n.probe.wavelengths = np.array([760.0, 850.0])
        n.probe.sourcePos3D = np.array([[0.0, 0.0, 0.0], [0.01, 0, 0], [0.1, 0, 0], [0.11, 0, 0]])
        n.probe.detectorPos3D = np.array([[0.0, 0.03, 0.0], [0.01, 0.03, 0], [0.1, 0.03, 0], [0.11, 0.03, 0]])
        n.probe.sourceLabels = np.array(["S1", "S2", "S3", "S4"])
        n.probe.detectorLabels = np.array(["D1", "D2", "D3", "D4"])
        n.stim.appendGroup()
        n.stim[0].name = "grasp"
        n.stim[0].data = np.array([[float(times[0]) + 20.0, 1.0, 1.0]])
        f.save()


@pytest.fixture()
def channel_map(tmp_path):
    p = tmp_path / "map.yaml"
    p.write_text(yaml.safe_dump({"channels": {c: f"{pair} {kind}" for c, (pair, kind) in PAIRS.items()}}))
    return p


def test_snirf_windows_equal_the_windows_of_the_same_samples(session, tmp_path, channel_map):
    # a device sampling regularly at the decoder's rate: the CSV session on the 5.2 Hz grid
    (grid, vals), *_ = uniform_grid(session.times, session.values, DEFAULT_SPEC.sample_rate_hz)
    grid = np.arange(len(grid)) / DEFAULT_SPEC.sample_rate_hz  # the device's clock from its start
    vals = vals * 1e-6  # SNIRF haemoglobin in M
    _write_snirf(tmp_path / "s.snirf", grid, vals)
    rec = read_snirf(tmp_path / "s.snirf", channel_map)
    assert rec.values.shape == vals.shape and rec.unit == "uM"
    np.testing.assert_allclose(rec.values, vals * 1e6, rtol=1e-9, atol=0)  # replayed in uM
    np.testing.assert_allclose(rec.times, grid, atol=1e-9)
    a, b = make_windows(rec.times, rec.values, stride=1), make_windows(grid, vals * 1e6, stride=1)
    assert len(a) == len(b) > 0
    np.testing.assert_allclose(a.features, b.features, rtol=1e-6, atol=1e-9)
    assert [m for _, m in rec.markers] == ["grasp"]
    # at twice the rate, MNE resamples it to the decoder's
    fine = np.arange(2 * len(grid) - 1) / (2 * DEFAULT_SPEC.sample_rate_hz)
    _write_snirf(tmp_path / "fast.snirf", fine, np.column_stack([np.interp(fine, grid, vals[:, c]) for c in range(8)]))
    fast = read_snirf(tmp_path / "fast.snirf", channel_map)
    assert abs(1 / np.median(np.diff(fast.times)) - DEFAULT_SPEC.sample_rate_hz) < 1e-6
    assert "resampled 10.4 -> 5.2 Hz" in fast.summary


def test_snirf_and_channel_map_errors_name_the_file(session, tmp_path, channel_map):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"channels": {"L_O_DSI": "S1_D1 hbo", "X": "S9_D9 hbo"}}))
    with pytest.raises(RecordingError, match=r"bad\.yaml: 'channels' must name each feature channel .*unknown \['X'\]; "
                                             r"missing \['L_D_DSI'"):
        read_channel_map(bad, DEFAULT_SPEC)  # a decoder's montage: exactly its channels
    assert read_channel_map(bad).spec.channels == ("L_O_DSI", "X")  # else the map's names are the montage
    bad.write_text("- just a list")
    with pytest.raises(RecordingError, match=r"bad\.yaml: expected a mapping with key 'channels'"):
        read_channel_map(bad)
    (grid, vals), *_ = uniform_grid(session.times[:200], session.values[:200], DEFAULT_SPEC.sample_rate_hz)
    _write_snirf(tmp_path / "s.snirf", grid - grid[0], vals * 1e-6)
    wrong = tmp_path / "wrong.yaml"
    m = yaml.safe_load(channel_map.read_text())
    m["channels"]["L_O_DSI"] = "S7_D7 hbo"
    wrong.write_text(yaml.safe_dump(m))
    with pytest.raises(RecordingError, match=r"s\.snirf: the channel map .*wrong\.yaml names channels the file does "
                                             r"not have: \{'L_O_DSI': 'S7_D7 hbo'\}"):
        read_snirf(tmp_path / "s.snirf", wrong)
    (tmp_path / "junk.snirf").write_bytes(b"not hdf5")
    with pytest.raises(RecordingError, match=r"junk\.snirf: not a readable SNIRF file"):
        read_snirf(tmp_path / "junk.snirf", channel_map)
    with pytest.raises(RecordingError, match="parameter 'recording' is empty"):
        file_schedule("snirf", "", channel_map=str(channel_map))


def test_snirf_raw_intensity_goes_through_optical_density_to_haemoglobin(tmp_path, channel_map):
    import mne
    import snirf

    n, rate = 400, DEFAULT_SPEC.sample_rate_hz
    t = np.arange(n) / rate
    rng = np.random.default_rng(0)
    inten = np.column_stack([1.0 + 0.02 * np.sin(2 * np.pi * 0.1 * t + k) + 0.001 * rng.standard_normal(n)
                             for k in range(8)])
    with snirf.Snirf(str(tmp_path / "cw.snirf"), "w") as f:
        f.nirs.appendGroup()
        nirs = f.nirs[0]
        for k, v in (("SubjectID", "007"), ("MeasurementDate", "2026-12-19"), ("MeasurementTime", "12:00:00"),
                     ("LengthUnit", "m"), ("TimeUnit", "s"), ("FrequencyUnit", "Hz")):
            setattr(nirs.metaDataTags, k, v)
        nirs.data.appendGroup()
        d = nirs.data[0]
        d.time, d.dataTimeSeries = t, inten
        for k in range(8):
            d.measurementList.appendGroup()
            ml = d.measurementList[k]
            ml.sourceIndex = ml.detectorIndex = k // 2 + 1
            ml.wavelengthIndex, ml.dataType, ml.dataTypeIndex = k % 2 + 1, 1, 1
        nirs.probe.wavelengths = np.array([760.0, 850.0])
        nirs.probe.sourcePos3D = np.array([[0.0, 0, 0], [0.05, 0, 0], [0.1, 0, 0], [0.15, 0, 0]])
        nirs.probe.detectorPos3D = np.array([[0.0, 0.03, 0], [0.05, 0.03, 0], [0.1, 0.03, 0], [0.15, 0.03, 0]])
        nirs.probe.sourceLabels = np.array(["S1", "S2", "S3", "S4"])
        nirs.probe.detectorLabels = np.array(["D1", "D2", "D3", "D4"])
        f.save()
    rec = read_snirf(tmp_path / "cw.snirf", channel_map)
    assert rec.unit == "uM"
    assert "raw intensity -> optical density -> haemoglobin (MNE, ppf 6)" in rec.summary
    # the path documented in sources/files.py, step by step with MNE's own functions
    raw = mne.io.read_raw_snirf(str(tmp_path / "cw.snirf"), preload=True, verbose="error")
    hb = mne.preprocessing.nirs.beer_lambert_law(mne.preprocessing.nirs.optical_density(raw), ppf=6.0)
    want = hb.get_data(picks=[f"{PAIRS[c][0]} {PAIRS[c][1]}" for c in CH]).T
    np.testing.assert_allclose(rec.values, want * 1e6)  # M -> uM
    assert rec.values.shape == (n, 8) and np.all(np.isfinite(rec.values))


def test_a_snirf_file_that_pulls_its_data_from_another_file_is_refused(tmp_path, channel_map):
    """Issue 39: HDF5 external storage, external links and virtual datasets made the replay read
    another local file's bytes as the recording; each is refused, naming the dataset."""
    import h5py

    times = np.arange(0, 120, 1 / 5.2)
    good = tmp_path / "good.snirf"
    _write_snirf(good, times, np.random.default_rng(0).standard_normal((len(times), len(CH))) * 1e-6)
    secret = tmp_path / "secret.bin"
    secret.write_bytes(np.arange(len(times) * len(CH), dtype=np.float64).tobytes())
    ext = tmp_path / "external.snirf"
    ext.write_bytes(good.read_bytes())
    with h5py.File(ext, "a") as f:
        del f["nirs/data1/dataTimeSeries"]
        f.create_dataset("nirs/data1/dataTimeSeries", shape=(len(times), len(CH)), dtype="f8",
                         external=[(str(secret), 0, h5py.h5f.UNLIMITED)])
    with pytest.raises(RecordingError, match=r"external\.snirf: refused.*/nirs/data1/dataTimeSeries keeps its data in "
                                              r".*secret\.bin.*external storage"):
        read_snirf(ext, channel_map)
    link = tmp_path / "link.snirf"
    link.write_bytes(good.read_bytes())
    with h5py.File(link, "a") as f:
        f["nirs/probe/elsewhere"] = h5py.ExternalLink(str(good), "/nirs/probe")
    with pytest.raises(RecordingError, match=r"/nirs/probe/elsewhere is an external link to .*good\.snirf"):
        read_snirf(link, channel_map)
    virt = tmp_path / "virtual.snirf"
    virt.write_bytes(good.read_bytes())
    with h5py.File(virt, "a") as f:
        layout = h5py.VirtualLayout(shape=(len(times),), dtype="f8")
        layout[:] = h5py.VirtualSource(str(good), "nirs/data1/time", shape=(len(times),))
        del f["nirs/data1/time"]
        f.create_virtual_dataset("nirs/data1/time", layout)
    with pytest.raises(RecordingError, match=r"/nirs/data1/time is a virtual dataset"):
        read_snirf(virt, channel_map)
    assert read_snirf(good, channel_map) is not None  # a self-contained file still loads


def test_a_cut_xdf_replays_what_it_holds_and_a_lying_one_is_refused_naming_where(tmp_path):
    """Issue 39: a truncated XDF (60 % of its bytes) replayed part of its samples and none of its
    markers without a word; a header chunk claiming 2**62 bytes gave a bare MemoryError; two NIRS
    streams did not name the xdf_stream parameter. Issue 37: the cut file replays its complete
    chunks and says what is missing; one cut inside its headers is refused."""
    times = np.arange(0, 200, 1 / 5.2)
    good = tmp_path / "good.xdf"
    _xdf(good, times, np.random.default_rng(0).standard_normal((len(times), len(CH))),
         markers=[(10.0, "grasp"), (20.0, "lift")])
    assert read_xdf(good).values.shape[0] == len(times)
    cut = tmp_path / "cut.xdf"
    cut.write_bytes(good.read_bytes()[: int(0.6 * good.stat().st_size)])
    rec = read_xdf(cut)
    assert 0 < len(rec.times) < len(times) and "(file cut short)" in rec.summary
    assert re.search(r"cut\.xdf: the file is cut short: chunk \d+ at byte [\d,]+ claims [\d,]+ bytes, [\d,]+ of them are "
                     r"there .*how many samples are lost is not known", rec.notes[0])
    logged = []
    file_schedule("xdf", str(cut), log=logged.append)
    assert any("cut short" in line for line in logged)
    head = tmp_path / "head.xdf"
    head.write_bytes(good.read_bytes()[:40])
    with pytest.raises(RecordingError, match=r"head\.xdf: not a readable XDF file \(truncated or damaged\): chunk [01] at "
                                             r"byte [\d,]+ claims .*nothing of it was replayed"):
        read_xdf(head)
    lying = tmp_path / "lying.xdf"
    raw = good.read_bytes()
    lying.write_bytes(raw[:4] + bytes([8]) + (2**62).to_bytes(8, "little") + raw[5 + raw[4]:])
    with pytest.raises(RecordingError, match=r"lying\.xdf: .*chunk 0 at byte 4 claims 4,611,686,018,427,387,904 bytes"):
        read_xdf(lying)
    two = tmp_path / "two.xdf"
    write_xdf(two, [{"name": n, "type": "NIRS", "labels": CH, "times": times, "values": np.ones((len(times), len(CH))),
                     "clock_offset": 0.0} for n in ("Imagent", "NIRSport")])
    with pytest.raises(RecordingError, match=r"set the parameter 'xdf_stream' to one of \['Imagent', 'NIRSport'\]"):
        read_xdf(two)
