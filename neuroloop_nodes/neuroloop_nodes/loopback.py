"""Nothing listens beyond loopback unless the user asks: the middleware's own allow-lists, set here.

- DDS: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` limits whom a node looks for, not who can reach
  it; Fast DDS still binds its discovery and data sockets to 0.0.0.0. ``use_loopback_dds()`` points
  ``FASTRTPS_DEFAULT_PROFILES_FILE`` at ``config/fastdds_loopback.xml`` (UDPv4 allow-listed to
  127.0.0.1, plus shared memory) before rclpy starts; a profile the user names there is kept, with
  a warning that its transports, not ours, decide what is exposed.
- LSL: liblsl binds an outlet's data servers (TCP and UDP, 16572 and up) to every interface
  whatever its configuration says, so a player is kept private by a network namespace of its own
  (``./nl up`` with the LSL source runs the graph in one); ``private_network()`` says whether this
  process is in one, so a player outside one warns which ports it exposes.

ROS-free and import-light: the nodes, the CLI and the tests call it first.
"""

from __future__ import annotations

import os
import socket
import sys
from pathlib import Path

DDS_PROFILE_VAR = "FASTRTPS_DEFAULT_PROFILES_FILE"
DDS_PROFILE = "fastdds_loopback.xml"
_warned: set[str] = set()


def config_file(name: str) -> Path:
    """A file of the package's config/ (source checkout or colcon-installed share/)."""
    here = Path(__file__).resolve()
    for cand in (here.parents[1] / "config" / name,  # source checkout: neuroloop_nodes/config
                 here.parents[4] / "share" / "neuroloop_nodes" / "config" / name):  # colcon install
        if cand.is_file():
            return cand
    raise FileNotFoundError(f"config/{name} (part of NeuroLoop's loopback-only network set-up) not found next to "
                            f"{here.parent}; reinstall the package (scripts/setup.sh)")


def warn_once(key: str, text: str) -> None:
    if key not in _warned:
        _warned.add(key)
        print(f"[WARN] {text}", file=sys.stderr, flush=True)


def use_loopback_dds() -> Path:
    """Make the ROS nodes this process starts (and its children) bind loopback only; returns the
    Fast DDS profile in force. Must run before rclpy.init."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    ours = config_file(DDS_PROFILE)
    user = os.environ.get(DDS_PROFILE_VAR, "")
    if user and not _same_file(Path(user), ours):
        warn_once("dds", f"DDS: {DDS_PROFILE_VAR}={user} is a Fast DDS profile of your own: its transports, not "
                         f"NeuroLoop's loopback allow-list ({ours.name}), decide which interfaces this process's "
                         "DDS sockets bind, so the nodes may be reachable from the network")
        return Path(user)
    os.environ[DDS_PROFILE_VAR] = str(ours)
    return ours


def _same_file(a: Path, b: Path) -> bool:
    try:  # the source tree's copy and the installed one are the same profile
        return a.resolve() == b.resolve() or a.read_bytes() == b.read_bytes()
    except OSError:
        return False


def private_network() -> bool:
    """True if this process's network namespace has no interface but loopback (nothing in it can
    be reached from another host)."""
    try:
        return {name for _, name in socket.if_nameindex()} <= {"lo"}
    except OSError:
        return False
