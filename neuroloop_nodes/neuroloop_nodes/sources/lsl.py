"""Live fNIRS over Lab Streaming Layer: a player that streams a recorded session, and a window source.

pylsl (the LSL project's own binding, whose wheel bundles liblsl) rather than mne-lsl: we need
an outlet, an inlet and clock offsets, not MNE's Raw-like buffers, and it adds no dependencies.

Network safety: LSL discovers streams by multicast on every interface by default. Before any LSL
object exists, ``use_loopback_config()`` points liblsl at ``config/lsl_api.cfg`` (machine scope,
loopback interface and peer, IPv6 off), or at the file a user names in ``NEUROLOOP_LSL_CONFIG``
for a real lab network. ``player``/``WindowSource`` call it themselves.

    python -m neuroloop_nodes.sources.lsl play DATASET --participant 001 --condition RW [--rate 1] [--burst 7]
    python -m neuroloop_nodes.sources.lsl list          # the LSL streams visible from here
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from neuroloop_nodes.data.features import DEFAULT_SPEC, FeatureSpec
from neuroloop_nodes.sources.windower import LiveWindow, OnlineWindower

STREAM_TYPE = "NIRS"
DEFAULT_NAME = "NeuroLoop-fNIRS"


class LslError(RuntimeError):
    """An LSL stream is missing or is not what the decoder expects."""


def config_path() -> Path:
    """The project's loopback-only liblsl configuration (source tree or installed share/)."""
    here = Path(__file__).resolve()
    for cand in (here.parents[2] / "config" / "lsl_api.cfg",  # source checkout: neuroloop_nodes/config
                 here.parents[5] / "share" / "neuroloop_nodes" / "config" / "lsl_api.cfg"):  # colcon install
        if cand.is_file():
            return cand
    raise LslError("config/lsl_api.cfg (NeuroLoop's loopback-only LSL configuration) not found; "
                   "refusing to start LSL with liblsl's defaults, which discover on every interface")


def use_loopback_config() -> Path:
    """Point liblsl at our configuration (or NEUROLOOP_LSL_CONFIG); must run before pylsl is used."""
    user = os.environ.get("NEUROLOOP_LSL_CONFIG")
    path = Path(user) if user else config_path()
    if not path.is_file():
        raise LslError(f"NEUROLOOP_LSL_CONFIG names {path}, which is not a readable file")
    if "pylsl" in sys.modules and os.environ.get("LSLAPICFG") != str(path):
        # liblsl reads its configuration once, at the first LSL call of the process
        import warnings

        warnings.warn("pylsl was imported before use_loopback_config(); LSLAPICFG set now applies only if "
                      "no LSL object was created yet", stacklevel=2)
    os.environ["LSLAPICFG"] = str(path)
    return path


def _pylsl():
    use_loopback_config()
    import pylsl

    return pylsl


def play(times: np.ndarray, values: np.ndarray, name: str = DEFAULT_NAME, channels=DEFAULT_SPEC.channels,
         rate_factor: float = 1.0, burst: int = 7, source_id: str = "neuroloop-player", wait_s: float = 10.0,
         log=print) -> int:
    """Stream samples (times: recording seconds, values (M, C)) as an LSL outlet; returns samples sent.

    Each sample keeps its recorded spacing in its LSL timestamp (anchored at the outlet's start);
    samples are released in bursts of ``burst`` (the Imagent sends about 7 at once) when the
    burst's last sample is due, at ``rate_factor`` times the recorded pace.
    """
    pylsl = _pylsl()
    if rate_factor <= 0:
        raise ValueError(f"rate_factor must be > 0, got {rate_factor}")
    times = np.asarray(times, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    info = pylsl.StreamInfo(name, STREAM_TYPE, values.shape[1], pylsl.IRREGULAR_RATE, "double64", source_id)
    chans = info.desc().append_child("channels")
    for c in channels:
        ch = chans.append_child("channel")
        ch.append_child_value("label", c)
        ch.append_child_value("type", "NIRS")
    outlet = pylsl.StreamOutlet(info)
    deadline = time.monotonic() + wait_s
    while not outlet.have_consumers() and time.monotonic() < deadline:
        time.sleep(0.05)
    lsl0, wall0, t0 = pylsl.local_clock(), time.monotonic(), times[0]
    sent = 0
    for i in range(0, len(times), max(1, burst)):
        j = min(len(times), i + max(1, burst))
        delay = wall0 + (times[j - 1] - t0) / rate_factor - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        for k in range(i, j):
            outlet.push_sample(values[k].tolist(), lsl0 + (times[k] - t0), pushthrough=(k == j - 1))
        sent = j
    log(f"lsl player: sent {sent} samples of stream {name!r} ({rate_factor:g}x, bursts of {burst})")
    time.sleep(0.5)  # let the last chunk leave before the outlet is destroyed
    return sent


class WindowSource:
    """Resolve one LSL NIRS stream, check its channels, and yield the training-grid windows of it."""

    def __init__(self, name: str = DEFAULT_NAME, spec: FeatureSpec = DEFAULT_SPEC, hop: int = 5,
                 resolve_timeout_s: float = 10.0, max_gap_s: float = 2.0):
        pylsl = _pylsl()
        self.spec, self.name = spec, name
        found = [s for s in pylsl.resolve_byprop("name", name, timeout=resolve_timeout_s) if s.type() == STREAM_TYPE]
        if not found:
            visible = [f"{s.name()} ({s.type()})" for s in pylsl.resolve_streams(wait_time=1.0)]
            raise LslError(f"no LSL stream named {name!r} of type {STREAM_TYPE!r} within {resolve_timeout_s:g} s; "
                           f"visible: {visible or 'none'}")
        self.inlet = pylsl.StreamInlet(found[0], max_buflen=60, recover=True)
        info = self.inlet.info(timeout=resolve_timeout_s)
        labels, ch = [], info.desc().child("channels").child("channel")
        while not ch.empty():
            labels.append(ch.child_value("label"))
            ch = ch.next_sibling()
        expected = list(spec.channels)
        if info.channel_count() != len(expected) or labels != expected:
            raise LslError(f"LSL stream {name!r} offers {info.channel_count()} channels {labels}; the decoder's "
                           f"feature spec {spec.spec_id} expects {len(expected)} channels {expected}")
        self.windower = OnlineWindower(spec, hop, max_gap_s)
        self.samples = self.clock_errors = 0
        self.offset = 0.0  # remote LSL clock -> ours (time_correction)

    @property
    def gaps(self) -> int:
        return self.windower.gaps

    def poll(self, timeout_s: float = 0.2) -> list[LiveWindow]:
        """Windows completed by the samples that arrived within ``timeout_s`` (on the local LSL clock)."""
        chunk, ts = self.inlet.pull_chunk(timeout=timeout_s, max_samples=1024)
        if not ts:
            return []
        try:
            self.offset = self.inlet.time_correction(timeout=1.0)
        except Exception:  # pylsl's TimeoutError / LostError while the outlet is away: keep the last estimate
            self.clock_errors += 1
        self.samples += len(ts)
        return self.windower.push(np.asarray(ts) + self.offset, np.asarray(chunk, dtype=np.float64))

    def close(self) -> None:
        self.inlet.close_stream()


def _main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="neuroloop_nodes.sources.lsl", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    pl = sub.add_parser("play", help="stream one recorded FilteredData session as an LSL outlet")
    pl.add_argument("dataset")
    pl.add_argument("--participant", default="001")
    pl.add_argument("--condition", default="RW")
    pl.add_argument("--name", default=DEFAULT_NAME)
    pl.add_argument("--rate", type=float, default=1.0, help="times the recorded pace")
    pl.add_argument("--burst", type=int, default=7, help="samples released together")
    pl.add_argument("--wait", type=float, default=10.0, help="seconds to wait for a consumer first")
    sub.add_parser("list", help="list the LSL streams visible from here")
    a = p.parse_args(argv)
    if a.cmd == "list":
        pylsl = _pylsl()
        for s in pylsl.resolve_streams(wait_time=2.0):
            print(f"{s.name()}\t{s.type()}\t{s.channel_count()} ch\t{s.hostname()}\t{s.source_id()}")
        return 0
    from neuroloop_nodes.data.loader import load_dataset

    ds = load_dataset(a.dataset)
    pid = a.participant.zfill(3)
    ses = [s for s in ds.sessions if s.participant == pid and s.condition == a.condition]
    if not ses:
        print(f"error: {a.dataset}: no FilteredData session {pid}_{a.condition}; have "
              f"{sorted(s.key for s in ds.sessions)}", file=sys.stderr)
        return 2
    play(ses[0].times, ses[0].values, a.name, rate_factor=a.rate, burst=a.burst, wait_s=a.wait)
    return 0


if __name__ == "__main__":
    sys.exit(_main())
