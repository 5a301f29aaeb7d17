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

    python -m neuroloop_nodes.loopback private -- CMD [ARGS...]   # CMD in a namespace of its own
"""

from __future__ import annotations

import ctypes
import errno
import fcntl
import ipaddress
import os
import socket
import struct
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
    raise FileNotFoundError(f"config/{name} (a file of NeuroLoop's package config/) not found next to "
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


def is_loopback(host: str) -> bool:
    """A loopback address or "localhost" (what a server may bind without exposing anything)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def private_network() -> bool:
    """True if this process's network namespace has no interface but loopback (nothing in it can
    be reached from another host)."""
    try:
        return {name for _, name in socket.if_nameindex()} <= {"lo"}
    except OSError:
        return False


# --- a private network namespace (liblsl's outlet cannot be bound to loopback) -----------------
CLONE_NEWNET, CLONE_NEWUSER = 0x40000000, 0x10000000
SIOCGIFFLAGS, SIOCSIFFLAGS, IFF_UP = 0x8913, 0x8914, 0x1


class NamespaceError(OSError):
    """No private network namespace could be made here (not root, user namespaces off)."""


def _unshare(flags: int) -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.unshare(flags) != 0:
        e = ctypes.get_errno()
        raise OSError(e, os.strerror(e))


def enter_private_network() -> str:
    """Move this process into a new network namespace whose only interface is loopback (up);
    returns how: "root" or "user namespace". Raises NamespaceError where neither works.

    Written with ctypes (unshare(2) is in Python's os module only from 3.12) so that no unshare or
    ip binary is needed."""
    uid, gid = os.getuid(), os.getgid()
    try:
        _unshare(CLONE_NEWNET)
        how = "root"
    except OSError as first:
        try:  # unprivileged: a user namespace of our own, in which we may make the network one
            _unshare(CLONE_NEWUSER | CLONE_NEWNET)
            for name, text in (("setgroups", "deny"), ("uid_map", f"0 {uid} 1"), ("gid_map", f"0 {gid} 1")):
                with open(f"/proc/self/{name}", "w") as fh:
                    fh.write(text)
            how = "user namespace"
        except OSError as second:
            raise NamespaceError(errno.EPERM, f"cannot make a private network namespace here ({first.strerror}; "
                                              f"as a user namespace: {second.strerror})") from None
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:  # bring lo up
        req = struct.pack("16sH14x", b"lo", 0)
        flags = struct.unpack("16sH14x", fcntl.ioctl(s.fileno(), SIOCGIFFLAGS, req))[1]
        fcntl.ioctl(s.fileno(), SIOCSIFFLAGS, struct.pack("16sH14x", b"lo", flags | IFF_UP))
    return how


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) < 3 or argv[0] != "private" or argv[1] != "--":
        print("usage: python -m neuroloop_nodes.loopback private -- CMD [ARGS...]", file=sys.stderr)
        return 2
    try:
        how = enter_private_network()
    except NamespaceError as exc:
        print(f"error: {exc.strerror}. The LSL graph runs in one so that liblsl's outlet (TCP and UDP on every "
              "interface, port 16572 and up) cannot be reached from the network. Run as root or enable user "
              "namespaces (sysctl kernel.unprivileged_userns_clone=1); or, to expose the stream on purpose, "
              "NEUROLOOP_LSL_EXPOSE=1", file=sys.stderr)
        return 2
    print(f"[INFO] network: private namespace ({how}), loopback only: nothing in it can be reached from another "
          "host", file=sys.stderr, flush=True)
    os.execvp(argv[2], argv[2:])
    return 0  # not reached


if __name__ == "__main__":
    sys.exit(main())
