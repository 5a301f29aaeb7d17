"""Prove that NeuroLoop's LSL traffic stays on loopback: capture every non-loopback interface
while a player streams a session to a window source on this machine, with the project's
liblsl configuration, and count LSL packets (its ports 16571-16604, its multicast groups,
broadcast). Needs root (a raw AF_PACKET socket); prints a table and exits 1 if any LSL packet
was seen.

    .venv/bin/python benchmarks/lsl_network_check.py DATASET [--seconds 20]
"""

from __future__ import annotations

import argparse
import ipaddress
import json
import os
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "neuroloop_nodes"))

LSL_PORTS = range(16571, 16605)  # MulticastPort 16571, BasePort 16572 + PortRange 32


def _interfaces() -> list[str]:
    return [n for n in os.listdir("/sys/class/net") if n != "lo"
            and open(f"/sys/class/net/{n}/operstate").read().strip() in ("up", "unknown")]


def _classify(frame: bytes):
    """(is_lsl, summary) of one Ethernet frame."""
    eth = struct.unpack("!H", frame[12:14])[0]
    if eth == 0x0800 and len(frame) >= 34:
        ihl = (frame[14] & 0x0F) * 4
        proto, src, dst = frame[23], socket.inet_ntoa(frame[26:30]), socket.inet_ntoa(frame[30:34])
        l4 = 14 + ihl
    elif eth == 0x86DD and len(frame) >= 54:
        proto = frame[20]
        src, dst = str(ipaddress.IPv6Address(frame[22:38])), str(ipaddress.IPv6Address(frame[38:54]))
        l4 = 54
    else:
        return False, f"ethertype {eth:#06x}"
    sport = dport = None
    if proto in (6, 17) and len(frame) >= l4 + 4:
        sport, dport = struct.unpack("!HH", frame[l4:l4 + 4])
    lsl = (sport in LSL_PORTS or dport in LSL_PORTS or dst in ("239.255.172.215", "224.0.0.183", "255.255.255.255")
           or dst.lower().endswith("113d:6fdd:2c17:a643:ffe2:1bd1:3cd2"))
    return lsl, f"{'tcp' if proto == 6 else 'udp' if proto == 17 else proto} {src}:{sport} -> {dst}:{dport}"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dataset")
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--json")
    p.add_argument("--control", help="a command that uses the network (e.g. a package-index query), run first "
                                     "to show the capture sees traffic on these interfaces")
    a = p.parse_args()
    ifaces = _interfaces()
    socks = []
    for n in ifaces:
        s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.ntohs(0x0003))
        s.bind((n, 0))
        s.settimeout(0.2)
        socks.append((n, s))
    counts = {n: {"frames": 0, "lsl": 0, "examples": []} for n in ifaces}
    stop = threading.Event()

    def capture(name, s):
        while not stop.is_set():
            try:
                frame = s.recv(65535)
            except socket.timeout:
                continue
            c = counts[name]
            c["frames"] += 1
            lsl, what = _classify(frame)
            if lsl:
                c["lsl"] += 1
                if len(c["examples"]) < 5:
                    c["examples"].append(what)

    threads = [threading.Thread(target=capture, args=x, daemon=True) for x in socks]
    for t in threads:
        t.start()
    control = None
    if a.control:
        subprocess.run(a.control, shell=True, capture_output=True, timeout=120)
        time.sleep(0.5)
        control = {n: c["frames"] for n, c in counts.items()}
        for c in counts.values():
            c["frames"] = 0
    from neuroloop_nodes.sources.lsl import WindowSource, use_loopback_config

    cfg = use_loopback_config()
    env = dict(os.environ, PYTHONPATH=str(ROOT / "neuroloop_nodes"))
    player = subprocess.Popen([sys.executable, "-m", "neuroloop_nodes.sources.lsl", "play", a.dataset, "--rate-factor", "10",
                               "--stream-name", "nl-network-check", "--wait-for-consumer-s", "10"], env=env)
    src = WindowSource(name="nl-network-check", resolve_timeout_s=20)
    windows, t_end = 0, time.monotonic() + a.seconds
    while time.monotonic() < t_end and (player.poll() is None or windows == 0):
        windows += len(src.poll(0.2))
    player.kill()
    stop.set()
    for t in threads:
        t.join()
    print(f"liblsl configuration: {cfg}")
    print(f"player -> LSL -> window source: {windows} windows from {src.samples} samples in {a.seconds:g} s at most")
    if control is not None:
        print(f"control command {a.control!r}: frames seen " + ", ".join(f"{n} {k}" for n, k in control.items()))
    print(f"{'interface':<10}{'frames seen':>12}{'LSL frames':>12}")
    for n, c in counts.items():
        print(f"{n:<10}{c['frames']:>12}{c['lsl']:>12}  {'; '.join(c['examples'])}")
    if a.json:
        Path(a.json).write_text(json.dumps({"config": str(cfg), "windows": windows, "control": control, "interfaces": counts}, indent=2))
    return 1 if any(c["lsl"] for c in counts.values()) or windows == 0 else 0


if __name__ == "__main__":
    sys.exit(main())
