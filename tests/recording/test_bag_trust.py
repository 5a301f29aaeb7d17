"""Nothing recorded is lost or overwritten without a backup: recover, metadata.yaml, QoS, bag info, ./nl help."""

from __future__ import annotations

import json
import os
import stat
import subprocess

import pytest
import yaml

from neuroloop_nodes.recording.bag import BagError
from neuroloop_nodes.recording.reader import BagReader
from neuroloop_nodes.recording.recover import recover
from neuroloop_nodes.recording.metadata import read_metadata, write_metadata
from neuroloop_nodes.recording.qos_profiles import QosSpec, with_declared_history

from .conftest import REPO
from .test_bag import write_bag


def _cut_bag(tmp_path, typestore, definitions, name="c", keep=None):
    """A bag as a crash leaves it (chunks, no summary), its metadata.yaml as the writer last wrote it.

    With ``keep`` (bytes): a finished bag whose .mcap was cut afterwards (a truncated copy), so its
    metadata.yaml counts more than the file holds."""
    w, _ = write_bag(tmp_path / name, typestore, definitions, n=50, chunk_size=2048)
    mcap = tmp_path / name / f"{name}_0.mcap"
    data, meta = mcap.read_bytes(), (tmp_path / name / "metadata.yaml").read_bytes()
    w.close()
    if keep is None:
        mcap.write_bytes(data[: len(data) - 100])
        (tmp_path / name / "metadata.yaml").write_bytes(meta)  # as it was when the writer died
    else:
        mcap.write_bytes(mcap.read_bytes()[:keep])
    return tmp_path / name, mcap


def test_recover_keeps_backups_of_both_files(tmp_path, typestore, definitions):
    bag, mcap = _cut_bag(tmp_path, typestore, definitions)
    before_mcap, before_meta = mcap.read_bytes(), (bag / "metadata.yaml").read_bytes()
    rep = recover(bag)
    assert not rep.was_complete and BagReader(bag).complete
    assert (bag / "c_0.mcap.orig").read_bytes() == before_mcap
    assert (bag / "metadata.yaml.orig").read_bytes() == before_meta
    assert "backups:" in str(rep) and "c_0.mcap.orig" in str(rep)
    # a second rewrite never overwrites the first backup
    rep2 = recover(bag, force=True)
    assert (bag / "c_0.mcap.orig").read_bytes() == before_mcap and (bag / "c_0.mcap.orig.1").is_file()
    assert [b.name for b in rep2.backups] == ["c_0.mcap.orig.1", "metadata.yaml.orig.1"]


def test_recover_refuses_to_record_fewer_messages_than_metadata_counted(tmp_path, typestore, definitions):
    bag, mcap = _cut_bag(tmp_path, typestore, definitions, keep=100)  # cut to 100 bytes: nothing left
    meta_before = (bag / "metadata.yaml").read_bytes()
    counted = read_metadata(bag).message_count
    assert counted > 200
    with pytest.raises(BagError, match=rf"counts {counted} messages but c_0\.mcap \(100 bytes.*holds only 0.*Nothing was "
                                       r"changed.*--accept-loss"):
        recover(bag)
    assert mcap.stat().st_size == 100 and (bag / "metadata.yaml").read_bytes() == meta_before
    assert not list(bag.glob("*.orig"))
    rep = recover(bag, accept_loss=True)
    assert rep.messages == 0 and rep.lost_vs_metadata == counted
    assert f"LOST: metadata.yaml counted {counted} messages, the file held only 0" in str(rep)
    assert (bag / "metadata.yaml.orig").read_bytes() == meta_before  # the old count survives in the backup
    assert yaml.safe_load((bag / "metadata.yaml.orig").read_text())["rosbag2_bagfile_information"]["message_count"] == counted


def test_metadata_yaml_is_mode_644(tmp_path, typestore, definitions):
    w, _ = write_bag(tmp_path / "m", typestore, definitions, n=3)
    w.close()
    assert stat.S_IMODE(os.stat(tmp_path / "m" / "metadata.yaml").st_mode) == 0o644
    write_metadata(tmp_path / "m", read_metadata(tmp_path / "m"))
    assert stat.S_IMODE(os.stat(tmp_path / "m" / "metadata.yaml").st_mode) == 0o644


def test_declared_history_fills_what_discovery_loses():
    declared = QosSpec(history="keep_last", depth=1000, reliability="reliable", durability="transient_local")
    found = QosSpec(history="unknown", depth=0, reliability="reliable", durability="transient_local")
    got = with_declared_history(found, declared)
    assert (got.history, got.depth, got.reliability, got.durability) == ("keep_last", 1000, "reliable", "transient_local")
    other = QosSpec(history="unknown", depth=0, reliability="best_effort", durability="volatile")
    assert with_declared_history(other, declared) == other  # a publisher that is not ours: left unknown
    assert with_declared_history(found, None) == found
    known = QosSpec(history="keep_all", depth=0, durability="transient_local")
    assert with_declared_history(known, declared) == known


def test_the_graphs_declared_profiles_cover_its_topics():
    pytest.importorskip("rclpy")
    from neuroloop_nodes.nodes import qos

    decl = {k: QosSpec.from_rclpy(v) for k, v in qos.DECLARED.items()}
    assert (decl["fnirs/windows"].history, decl["fnirs/windows"].depth) == ("keep_last", 1000)
    assert (decl["policy_weights"].depth, decl["joint_states"].reliability) == (1, "best_effort")
    assert set(decl) == {qos.TOPIC_WINDOWS, qos.TOPIC_FEEDBACK, qos.TOPIC_EPISODES, qos.TOPIC_DEMONSTRATIONS,
                         qos.TOPIC_WEIGHTS, qos.TOPIC_STATUS, qos.TOPIC_JOINTS, qos.TOPIC_SCENE_POSES}


def test_sample_bag_metadata_names_its_own_folder_and_real_qos():
    info = read_metadata(REPO / "bags" / "sample_loop")
    assert json.loads(info.custom_data["neuroloop_recorder"])["output_dir"] == "bags/sample_loop"
    for t in info.topics:
        for q in t.offered_qos_profiles:
            assert q.history == "keep_last" and q.depth > 0, t.name


def test_bag_info_says_when_metadata_is_ahead_of_the_file(tmp_path, typestore, definitions, capsys):
    from neuroloop_nodes.tools.nl_cli import main

    bag, _ = _cut_bag(tmp_path, typestore, definitions, keep=100)
    counted = read_metadata(bag).message_count
    assert main(["bag", "info", str(bag)]) == 0
    out = capsys.readouterr().out
    assert f"metadata.yaml says {counted} messages, the file holds 0: MORE than the file holds" in out
    assert "lags" not in out


def test_nl_help_lists_bag():
    out = subprocess.run([str(REPO / "nl"), "help"], capture_output=True, text=True, check=True).stdout
    assert "./nl bag info|play|recover" in out and "./nl setup" in out
