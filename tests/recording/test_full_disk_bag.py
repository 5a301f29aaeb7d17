"""A disk that fills up under the bag writer: the bag is closed at once, complete (summary, footer,
metadata.yaml) and read by rosbags and mcap-ros2-support with every message written before the disk
filled, in order. Without the reserve (disk_reserve_bytes=0) the same fill leaves a bag no seeking
reader opens: what the reserve is for. On a small tmpfs of its own."""

from __future__ import annotations

import errno

import pytest
from mcap_ros2.reader import read_ros2_messages
from rosbags.highlevel import AnyReader

from neuroloop_nodes.recording.bag import RESERVE_FILE, BagDiskFull, BagError, BagWriter
from neuroloop_nodes.recording.metadata import read_metadata


def _fill(writer: BagWriter, limit: int = 100_000) -> tuple[int, BaseException]:
    """Write numbered std_msgs/String messages (incompressible text of ~1 kB) until the writer fails."""
    import random

    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    String = ts.types["std_msgs/msg/String"]
    rng = random.Random(0)
    writer.add_topic("/fill", "std_msgs/msg/String")
    for i in range(limit):
        text = f"{i} " + "".join(rng.choice("abcdefghijklmnopqrstuvwxyz0123456789") for _ in range(1000))
        try:
            writer.write("/fill", ts.serialize_cdr(String(data=text), "std_msgs/msg/String"), 1_000_000_000 + i * 1000)
        except (BagDiskFull, OSError) as exc:
            return i, exc
    raise AssertionError(f"the disk did not fill within {limit} messages")


def _numbers_rosbags(bag) -> list[int]:
    with AnyReader([bag]) as ar:
        return [int(ar.deserialize(raw, con.msgtype).data.split()[0]) for con, _, raw in ar.messages()]


def test_full_disk_closes_the_bag_readable_with_everything_before(definitions, tmpfs):
    disk = tmpfs("2m")
    bag = disk / "run"
    w = BagWriter(bag, definitions=definitions, chunk_size=16 * 1024, compression="none",
                  disk_reserve_bytes=256 * 1024)
    assert (bag / RESERVE_FILE).stat().st_size == 256 * 1024  # the space is claimed at start
    i, exc = _fill(w)
    assert isinstance(exc, BagDiskFull), repr(exc)
    assert "is full" in str(exc) and str(bag) in str(exc)
    assert w.closed and not (bag / RESERVE_FILE).exists()
    n = exc.info.message_count
    assert 100 < n <= i + 1  # up to and with the message whose chunk needed the reserve

    meta = read_metadata(bag)
    assert meta.message_count == n and meta.topic("/fill").message_count == n
    assert _numbers_rosbags(bag) == list(range(n))
    got = [int(m.ros_msg.data.split()[0]) for m in read_ros2_messages(str(bag / "run_0.mcap"))]
    assert got == list(range(n))
    # writing on: refused, nothing changes
    with pytest.raises(BagError, match="is closed"):
        w.write("/fill", b"\0" * 8, 0)
    assert _numbers_rosbags(bag) == list(range(n))


def test_without_a_reserve_the_same_fill_leaves_a_bag_that_is_not_closed(definitions, tmpfs):
    disk = tmpfs("2m")
    bag = disk / "run"
    w = BagWriter(bag, definitions=definitions, chunk_size=16 * 1024, compression="none", disk_reserve_bytes=0)
    _, exc = _fill(w)
    assert isinstance(exc, OSError) and exc.errno == errno.ENOSPC
    with pytest.raises(Exception):  # no summary, no footer: a seeking reader refuses it
        list(read_ros2_messages(str(bag / "run_0.mcap")))


def test_a_reserve_the_disk_cannot_hold_is_refused_at_start(definitions, tmpfs):
    disk = tmpfs("1m")
    with pytest.raises(BagError, match=r"cannot reserve 4194304 bytes for closing the bag"):
        BagWriter(disk / "run", definitions=definitions, disk_reserve_bytes=4 * 1024 * 1024)
