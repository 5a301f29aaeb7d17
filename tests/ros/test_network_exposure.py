"""Nothing the loop runs can be reached from another host unless the user opens it on purpose.

1. Every socket of `./nl up`'s processes, listed from /proc: the dataset graph and the viz node (host
   namespace): every TCP listener and every UDP socket on loopback, except send-only DDS sockets
   (rmw_fastrtps adds a UDP transport of its own with LOCALHOST), each shown never to be read: a
   datagram sent to it stays in its queue. The LSL graph (`NEUROLOOP_SOURCE=lsl ./nl up`) runs in a
   network namespace of its own whose only interface is loopback.
2. Two network namespaces of the test's own, joined by a veth pair: from the other namespace a
   client cannot reach the DDS participants, the Foxglove server or the LSL outlet, and can where
   the user opens each (a DDS profile of their own, `allow_remote`, NEUROLOOP_LSL_EXPOSE), which
   the node then names in a warning. Traffic goes only over the veth pair the test made.
"""

from __future__ import annotations

import ipaddress
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest

from .conftest import REPO, executable
from .graph import Graph, lsl_params, write_params

pytestmark = pytest.mark.ros
PY = str(REPO / ".venv" / "bin" / "python")


# --- sockets from /proc -------------------------------------------------------------------
def _addr(hexaddr: str) -> tuple[str, int]:
    ip, port = hexaddr.split(":")
    raw = bytes.fromhex(ip)
    if len(raw) == 4:
        return str(ipaddress.IPv4Address(raw[::-1])), int(port, 16)
    words = b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4))
    return str(ipaddress.IPv6Address(words)), int(port, 16)


def sockets_of(pid: int) -> list[dict]:
    """The TCP and UDP sockets process ``pid`` holds, as its own network namespace lists them."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            m = re.match(r"socket:\[(\d+)\]", os.readlink(fd))
        except OSError:
            continue
        if m:
            inodes.add(int(m.group(1)))
    out = []
    for proto in ("tcp", "tcp6", "udp", "udp6"):
        for line in Path(f"/proc/{pid}/net/{proto}").read_text().splitlines()[1:]:
            f = line.split()
            if int(f[9]) in inodes:
                ip, port = _addr(f[1])
                out.append({"pid": pid, "proto": proto, "ip": ip, "port": port, "state": f[3],
                            "rx_queue": int(f[4].split(":")[1], 16), "inode": int(f[9])})
    return out


def descendants(pid: int) -> list[int]:
    children: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError):
                continue
            children.setdefault(ppid, []).append(int(d.name))
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo += children.get(p, [])
    return out


def loopback(ip: str) -> bool:
    return ipaddress.ip_address(ip).is_loopback


def non_loopback_address() -> str | None:
    """An address of this machine that is not loopback (where a remote host would send)."""
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect(("192.0.2.1", 9))  # no packet is sent: only the route is looked up
            ip = s.getsockname()[0]
        return None if loopback(ip) else ip
    except OSError:
        return None


def read_by_someone(socks: list[dict], host_ip: str | None) -> list[dict]:
    """Send each socket one datagram at the address a remote host would use; the sockets whose
    datagram was taken off the queue (somebody reads them)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as out:
        for s in socks:
            target = s["ip"] if s["ip"] not in ("0.0.0.0", "::") else (host_ip or "127.0.0.1")
            out.sendto(b"neuroloop exposure probe", (target, s["port"]))
    time.sleep(1.5)
    now = {x["inode"]: x for pid in {s["pid"] for s in socks} for x in sockets_of(pid)}
    return [s for s in socks if s["inode"] not in now or now[s["inode"]]["rx_queue"] == 0]


def test_every_socket_of_nl_up_is_on_loopback_or_never_read(start_node, loop_assets, tmp_path, ros_env, netns):
    # the dataset graph and the viz node, in this namespace, as ./nl up starts them
    params = write_params(tmp_path, loop_assets, tmp_path / "run", tmp_path / "bag", total_steps=100000)
    g = Graph(start_node, params)
    viz = start_node("viz", "--ros-args", "-p", "port:=0")
    viz.wait_for("ready", 90)
    host_ip = non_loopback_address()
    socks = [s for p in [*g.nodes.values(), viz] for s in sockets_of(p.proc.pid)]
    assert any(s["proto"] == "tcp" and s["state"] == "0A" for s in socks), "the viz node's server is listening"
    listeners = [s for s in socks if s["proto"].startswith("tcp") and s["state"] == "0A"]
    assert listeners and all(loopback(s["ip"]) for s in listeners), listeners
    udp = [s for s in socks if s["proto"].startswith("udp")]
    for p in [*g.nodes.values(), viz]:  # each participant's discovery and data sockets: on loopback
        assert sum(1 for s in udp if s["pid"] == p.proc.pid and loopback(s["ip"])) >= 2, (p.name, udp)
    beyond = [s for s in udp if not loopback(s["ip"])]
    assert len(beyond) <= 2 * (len(g.nodes) + 1), beyond  # at most the send sockets of rmw's own transport
    assert read_by_someone(beyond, host_ip) == [], "UDP sockets beyond loopback that are read"
    for p in [*g.nodes.values(), viz]:
        p.stop(signal.SIGINT, timeout=30)

    # the LSL graph: `NEUROLOOP_SOURCE=lsl ./nl up` runs the launch in a namespace of its own
    (tmp_path / "lsl").mkdir()
    lsl = lsl_params(tmp_path / "lsl", loop_assets)
    env = dict(ros_env)
    env.pop("LSLAPICFG", None)
    log = tmp_path / "lsl.log"
    with log.open("wb") as fh:
        p = subprocess.Popen([PY, "-m", "neuroloop_nodes.loopback", "private", "--", PY, "-m", "neuroloop_nodes.tools.nl_cli",
                              "launch", "--log-dir", str(tmp_path / "lsl_logs"), "neuroloop_nodes", "loop_lsl",
                              f"params_file:={lsl}"], env=env, stdout=fh, stderr=subprocess.STDOUT, cwd=REPO,
                             start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        outlet = []
        while not outlet and time.monotonic() < deadline:
            time.sleep(1.0)
            procs = [q for q in descendants(p.pid) if Path(f"/proc/{q}").exists()]
            outlet = [s for q in procs for s in sockets_of(q) if s["port"] == 16572 and s["state"] == "0A"]
        assert outlet, f"the LSL outlet never listened:\n{log.read_text()[-3000:]}"
        assert "private namespace" in log.read_text()
        ours = os.readlink("/proc/self/ns/net")
        for q in procs:
            if q == p.pid or not Path(f"/proc/{q}").exists():
                continue
            assert os.readlink(f"/proc/{q}/ns/net") != ours, f"process {q} of the LSL graph is in the host namespace"
            devs = [ln.split(":")[0].strip() for ln in Path(f"/proc/{q}/net/dev").read_text().splitlines()[2:]]
            assert devs == ["lo"], (q, devs)
        assert outlet[0]["ip"] == "0.0.0.0"  # what liblsl does: why the namespace is needed
    finally:
        os.killpg(p.pid, signal.SIGINT)
        try:
            p.wait(40)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
    # the launcher's account of where the cores went, printed and kept beside the node logs
    assert "[launch] CPU per node over" in log.read_text(), log.read_text()[-2000:]
    cpu = json.loads((tmp_path / "lsl_logs" / "cpu.json").read_text())
    assert {"learner", "decoder"} <= set(cpu["cpu_s"]) and all(c > 0 for c in cpu["cpu_s"].values()), cpu
    assert cpu["wall_s"] > 0


# --- two namespaces joined by a veth pair ---------------------------------------------------
@pytest.fixture()
def veth():
    """Namespaces A (10.77.0.1) and B (10.77.0.2) joined by a veth pair of their own."""
    if os.geteuid() != 0 or not shutil.which("ip"):
        if os.environ.get("CI"):
            pytest.fail("the exposure test needs root and ip (two network namespaces); CI has both")
        pytest.skip("needs root and ip (two network namespaces)")
    tag = f"{os.getpid() % 100000}"
    a, b = f"nlA{tag}", f"nlB{tag}"
    cmds = [["netns", "add", a], ["netns", "add", b], ["link", "add", f"va{tag}", "type", "veth", "peer", "name", f"vb{tag}"],
            ["link", "set", f"va{tag}", "netns", a], ["link", "set", f"vb{tag}", "netns", b],
            ["-n", a, "addr", "add", "10.77.0.1/24", "dev", f"va{tag}"], ["-n", b, "addr", "add", "10.77.0.2/24", "dev", f"vb{tag}"],
            ["-n", a, "link", "set", "lo", "up"], ["-n", b, "link", "set", "lo", "up"],
            ["-n", a, "link", "set", f"va{tag}", "up"], ["-n", b, "link", "set", f"vb{tag}", "up"]]
    try:
        for c in cmds:
            subprocess.run(["ip", *c], check=True, capture_output=True)
        yield {"A": a, "B": b, "a_ip": "10.77.0.1"}
    finally:
        for n in (a, b):
            subprocess.run(["ip", "netns", "del", n], capture_output=True)


def in_ns(ns: str, cmd: list[str]) -> list[str]:
    return ["ip", "netns", "exec", ns, *cmd]


CONNECT = """
import socket, sys
try:
    socket.create_connection((sys.argv[1], int(sys.argv[2])), timeout=3).close()
    print("connected")
except OSError as exc:
    print("refused", exc)
"""

DDS_TALKER = """
import sys, time, rclpy
from std_msgs.msg import String
rclpy.init()
n = rclpy.create_node("exposure_talker")
p = n.create_publisher(String, "exposure_probe", 10)
print("talking", flush=True)
t0 = time.time()
while time.time() - t0 < 60:
    p.publish(String(data="hi"))
    rclpy.spin_once(n, timeout_sec=0.1)
"""

DDS_SCAN = """
import time, rclpy
rclpy.init()
n = rclpy.create_node("exposure_scanner")
seen, t0 = set(), time.time()
while time.time() - t0 < 8 and "/exposure_probe" not in seen:
    rclpy.spin_once(n, timeout_sec=0.2)
    seen |= {t for t, _ in n.get_topic_names_and_types()}
print("SEEN" if "/exposure_probe" in seen else "NOT SEEN", sorted(seen))
"""


def connect_from(ns: str, ip: str, port: int) -> str:
    r = subprocess.run(in_ns(ns, [PY, "-c", CONNECT, ip, str(port)]), capture_output=True, text=True, timeout=30)
    return r.stdout.strip()


class Started:
    """A process in namespace A, output to a file; stopped at the end."""

    def __init__(self, ns: str, cmd: list[str], env: dict, log: Path):
        self.log, self._fh = log, log.open("wb")
        self.proc = subprocess.Popen(in_ns(ns, cmd), env=env, stdout=self._fh, stderr=subprocess.STDOUT, cwd=REPO,
                                     start_new_session=True)

    def wait_for(self, pattern: str, timeout: float) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            text = self.log.read_text(errors="replace")
            if re.search(pattern, text):
                return text
            if self.proc.poll() is not None:
                break
            time.sleep(0.2)
        raise AssertionError(f"no {pattern!r} within {timeout} s:\n{self.log.read_text(errors='replace')[-3000:]}")

    def stop(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self._fh.close()


def test_from_another_namespace_nothing_is_reachable_unless_the_user_opens_it(veth, ros_env, small_dataset, tmp_path):
    A, B, ip = veth["A"], veth["B"], veth["a_ip"]
    env = dict(ros_env, ROS_DOMAIN_ID="42")
    env.pop("LSLAPICFG", None)
    # the client in B tries hard: subnet discovery with A's address as a static peer, Fast DDS defaults
    client = {k: v for k, v in env.items() if k != "FASTRTPS_DEFAULT_PROFILES_FILE"}
    client.update(ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET", ROS_STATIC_PEERS=ip)
    open_profile = tmp_path / "users_own_profile.xml"  # a user's own profile: Fast DDS's default transports
    open_profile.write_text('<?xml version="1.0"?><profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">'
                            '<participant profile_name="p" is_default_profile="true"><rtps/></participant></profiles>')
    started: list[Started] = []

    def start(name, cmd, e=env):
        started.append(Started(A, cmd, e, tmp_path / f"{name}.log"))
        return started[-1]

    try:
        # DDS: a participant set up as every NeuroLoop process is (use_loopback_dds), then one with a profile of the user's
        boot = "from neuroloop_nodes.loopback import use_loopback_dds; use_loopback_dds()\n"
        t = start("dds", [PY, "-c", boot + DDS_TALKER])
        t.wait_for("talking", 30)
        scan = subprocess.run(in_ns(B, [PY, "-c", DDS_SCAN]), env=client, capture_output=True, text=True, timeout=60)
        assert scan.stdout.startswith("NOT SEEN"), scan.stdout + scan.stderr
        t.stop()
        t = start("dds_open", [PY, "-c", boot + DDS_TALKER], dict(env, FASTRTPS_DEFAULT_PROFILES_FILE=str(open_profile)))
        out = t.wait_for("talking", 30)
        assert f"FASTRTPS_DEFAULT_PROFILES_FILE={open_profile} is a Fast DDS profile of your own" in out
        scan = subprocess.run(in_ns(B, [PY, "-c", DDS_SCAN]), env=client, capture_output=True, text=True, timeout=60)
        assert scan.stdout.startswith("SEEN"), scan.stdout + scan.stderr  # the probe can tell
        t.stop()

        # Foxglove: the viz node's server, on loopback by default; allow_remote opens it, with a warning
        v = start("viz", [str(executable("viz")), "--ros-args", "-p", "port:=8765"])
        v.wait_for("ready", 90)
        assert connect_from(B, ip, 8765).startswith("refused")
        v.stop()
        v = start("viz_open", [str(executable("viz")), "--ros-args", "-p", "port:=8765", "-p", "host:=0.0.0.0",
                               "-p", "allow_remote:=true"])
        out = v.wait_for("ready", 90)
        assert "the Foxglove WebSocket server listens on 0.0.0.0:8765, beyond loopback" in out
        assert connect_from(B, ip, 8765) == "connected"
        v.stop()

        # LSL: the player as ./nl up runs it (a namespace of its own), then exposed on purpose
        play = [PY, "-m", "neuroloop_nodes.sources.lsl", "play", str(small_dataset[0]), "--participant", "001",
                "--repeat", "0", "--wait-for-consumer-s", "10"]
        pl = start("lsl", [PY, "-m", "neuroloop_nodes.loopback", "private", "--", *play])
        pl.wait_for("streaming", 60)
        time.sleep(3.0)  # the outlet is up a moment after the line
        assert "listens on every interface" not in pl.log.read_text()
        assert connect_from(B, ip, 16572).startswith("refused")
        pl.stop()
        pl = start("lsl_open", play)
        pl.wait_for("listens on every interface", 60)
        assert connect_from(B, ip, 16572) == "connected"
        pl.stop()
    finally:
        for s in started:
            s.stop()
