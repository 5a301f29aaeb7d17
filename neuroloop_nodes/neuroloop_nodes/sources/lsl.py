"""Live fNIRS over Lab Streaming Layer: a player that streams a recorded session, and a window source.

pylsl (the LSL project's own binding, whose wheel bundles liblsl) rather than mne-lsl: we need
an outlet, an inlet and clock offsets, not MNE's Raw-like buffers, and it adds no dependencies.

Network safety: LSL discovers streams by multicast on every interface by default. Before any LSL
object exists, ``use_loopback_config()`` points liblsl at ``config/lsl_api.cfg`` (machine scope,
loopback interface and peer, IPv6 off), or at the file a user names in ``NEUROLOOP_LSL_CONFIG``
for a real lab network. ``player``/``WindowSource`` call it themselves.

    python -m neuroloop_nodes.sources.lsl play DATASET --participant 001 [--interaction-task passive] [--rate-factor 1]
    python -m neuroloop_nodes.sources.lsl play RECORDING.xdf [--rate-factor 1]   # a LabRecorder file's NIRS stream
    python -m neuroloop_nodes.sources.lsl play RECORDING.snirf --channel-map MAP.yaml   # a SNIRF file's, as the map names them
    python -m neuroloop_nodes.sources.lsl list          # the LSL streams visible from here
    lsl_player --ros-args --params-file loop.yaml        # the player as a graph process (its `lsl_player` section)
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
import warnings
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import yaml

from neuroloop_nodes.configbase import (ConfigError, ConfigSection, add_config_options, check_choice, check_range,
                                        config_from_options, field_docs, type_hints)
from neuroloop_nodes.data.errors import DataFormatError
from neuroloop_nodes.data.features import DEFAULT_SPEC, FeatureSpec
from neuroloop_nodes.data.loader import load_dataset
from neuroloop_nodes.decoders.registry import read_artifact_meta
from neuroloop_nodes.defaults import INTERACTION_TASK, PARTICIPANT
from neuroloop_nodes.loopback import private_network, warn_once
from neuroloop_nodes.sources.base import WindowOut
from neuroloop_nodes.sources.lsl_errors import LslError, RecordingError, StreamNotFound
from neuroloop_nodes.data.recordings import read_recording
from neuroloop_nodes.sources.live import LiveMatcher, StreamClock
from neuroloop_nodes.sources.windower import OnlineWindower

STREAM_TYPE = "NIRS"
DEFAULT_NAME = "NeuroLoop-fNIRS"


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

        warnings.warn("pylsl was imported before use_loopback_config(); LSLAPICFG set now applies only if "
                      "no LSL object was created yet", stacklevel=2)
    if user:
        warn_once("lsl-config", f"LSL: NEUROLOOP_LSL_CONFIG={user} is a configuration of your own: liblsl's discovery "
                                "follows it, not NeuroLoop's loopback-only config/lsl_api.cfg, so streams may be "
                                "resolved from and announced to the network")
    os.environ["LSLAPICFG"] = str(path)
    return path


class LiveFeed:
    """The replay node's ``source: lsl``: an LSL stream cut into windows, each tagged with the online step
    it reacts to (sources/live.py LiveMatcher). ROS-free; the node only publishes what ``poll`` returns."""

    def __init__(self, stream: str, hop: int, max_gap_s: float, rate_factor: float, resolve_timeout_s: float,
                 delay_s: float, max_lag_s: float, match_wait_s: float, participant: str,
                 spec: FeatureSpec = DEFAULT_SPEC) -> None:
        self.stream, self.hop, self.max_gap_s, self.rate_factor = stream, hop, max_gap_s, rate_factor
        self.spec = spec  # the decoder's montage: the stream must offer exactly its channels
        self.resolve_timeout_s, self.participant = resolve_timeout_s, participant
        self.matcher = LiveMatcher(delay_s / rate_factor, max_lag_s / rate_factor, match_wait_s)
        self.source: WindowSource | None = None
        self.deadline: float | None = None
        self.next_index = self.gaps_logged = 0

    def open(self, now: float) -> str | None:
        """Try to open the stream (in slices of at most 1 s, so a stop request is seen meanwhile); the line
        to log once open, None while it is not there yet. ConfigError past ``resolve_timeout_s``."""

        if self.deadline is None:
            self.deadline = now + self.resolve_timeout_s
        try:
            self.source = WindowSource(self.stream, self.spec, self.hop, max(0.1, min(1.0, self.deadline - now)),
                                       self.max_gap_s, self.rate_factor)
        except StreamNotFound as exc:
            if time.monotonic() < self.deadline:
                return None
            raise ConfigError(f"parameter 'lsl_stream': {exc} (waited lsl_resolve_timeout_s = "
                              f"{self.resolve_timeout_s:g} s)") from None
        except LslError as exc:
            raise ConfigError(f"parameter 'lsl_stream': {exc}") from None
        return (f"LSL stream {self.stream!r} open: {len(self.spec.channels)} channels, "
                f"windows every {self.hop} grid samples")

    def poll(self, now: float) -> tuple[list, str | None]:
        """(the windows now matched or given up on, to publish; a warning if the stream had a new gap)."""
        for lw in self.source.poll(0.0):
            w = WindowOut(self.next_index, lw.end_time, lw.samples, lw.features, self.source.spec, "live",
                          participant=self.participant or "live", segment=lw.segment)
            self.next_index += 1
            self.matcher.add_window(w, self.source.clock.to_loop(lw.end_time), now)
        gap = None
        if self.source.gaps != self.gaps_logged:
            self.gaps_logged = self.source.gaps
            gap = (f"LSL stream {self.stream!r}: a gap in the samples ended a segment "
                   f"({self.source.gaps} so far; no window spans one)")
        return self.matcher.ready(now), gap

    def summary(self) -> str:
        return (f"LSL: {self.source.samples} samples, {self.matcher.matched} windows matched to online steps, "
                f"{self.matcher.unmatched} not, {self.source.gaps} gaps")

    def close(self) -> None:
        self.source.close()


def warn_if_exposed(name: str) -> None:
    """liblsl binds an outlet's data servers to every interface, whatever lsl_api.cfg says: outside a
    private network namespace, say what that exposes."""

    if not private_network():
        warn_once("lsl-outlet", f"LSL: the outlet {name!r} listens on every interface (liblsl's TCP and UDP data "
                                "servers, port 16572 and up): any host that can reach this machine can read the "
                                "fNIRS stream. Keep it on this machine in a private network namespace (`./nl up` "
                                "with NEUROLOOP_SOURCE=lsl runs the graph in one; or `python -m "
                                "neuroloop_nodes.loopback private -- CMD`)")


def _pylsl():
    use_loopback_config()
    # pylsl (liblsl) only on the LSL path
    import pylsl

    return pylsl


@dataclass
class LslPlayerConfig(ConfigSection):
    """What the LSL player streams and how: the graph's `lsl_player` parameters and `./nl lsl play`'s
    options, one name and one default each (both are generated from this section)."""

    dataset_dir: str = ""  # dataset directory (fNIRS2RL layout) holding the session, or an .xdf or .snirf file
    channel_map: str = ""  # an .xdf or .snirf file's channel map (needed for SNIRF): its names are the stream's labels
    participant: str = PARTICIPANT  # whose FilteredData session to stream
    interaction_task: str = INTERACTION_TASK  # passive (RW) or active (RP) session (loop-wide)
    rate_factor: float = 1.0  # times the recorded pace
    burst: int = 7  # samples released together
    stream_name: str = DEFAULT_NAME  # LSL stream name
    wait_for_consumer_s: float = 120.0  # wait this long for an inlet before streaming (it starts when one appears)
    repeat: int = 1  # play the session this many times (0 = until stopped)

    def validate(self) -> None:
        check_choice("lsl_player.interaction_task", self.interaction_task, ("passive", "active"))
        check_range("lsl_player.rate_factor", self.rate_factor, 0.0, lo_open=True)
        check_range("lsl_player.burst", self.burst, 1)
        check_range("lsl_player.wait_for_consumer_s", self.wait_for_consumer_s, 0.0)
        check_range("lsl_player.repeat", self.repeat, 0, hint="0 = until stopped")


# the `lsl_player` section of a parameters file: name -> (type, default, meaning), from the section
PLAYER_PARAMETERS = {f.name: (type_hints(LslPlayerConfig)[f.name], getattr(LslPlayerConfig(), f.name),
                              field_docs(LslPlayerConfig).get(f.name, "")) for f in fields(LslPlayerConfig)}


def play(times: np.ndarray, values: np.ndarray, name: str = DEFAULT_NAME, channels=DEFAULT_SPEC.channels,
         rate_factor: float = 1.0, burst: int = LslPlayerConfig.burst, source_id: str = "neuroloop-player",
         wait_s: float = 10.0, repeat: int = LslPlayerConfig.repeat, pause_s: float = 3.0, log=print, on_push=None) -> int:
    """Stream samples (times: recording seconds, values (M, C)) as an LSL outlet; returns samples sent.

    Each sample keeps its recorded spacing in its LSL timestamp (anchored at the outlet's start);
    samples are released in bursts of ``burst`` (the Imagent sends about 7 at once) when the
    burst's last sample is due, at ``rate_factor`` times the recorded pace. ``repeat`` plays the
    session that many times (0 = until stopped), each after a ``pause_s`` (recording seconds)
    pause, longer than the window source's gap limit, so no window spans two repetitions.
    ``on_push(lsl_timestamp, wall_time)``, if given, is called per burst (benchmarks).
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
    warn_if_exposed(name)
    deadline = time.monotonic() + wait_s
    while not outlet.have_consumers() and time.monotonic() < deadline:
        time.sleep(0.05)
    lsl0, wall0, t0 = pylsl.local_clock(), time.monotonic(), times[0]
    span = times[-1] - t0 + pause_s
    sent, k_rep = 0, 0
    while repeat == 0 or k_rep < repeat:
        shift = k_rep * span
        for i in range(0, len(times), max(1, burst)):
            j = min(len(times), i + max(1, burst))
            delay = wall0 + (times[j - 1] - t0 + shift) / rate_factor - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            for k in range(i, j):
                outlet.push_sample(values[k].tolist(), lsl0 + (times[k] - t0 + shift), pushthrough=(k == j - 1))
            if on_push is not None:
                on_push(lsl0 + (times[j - 1] - t0 + shift), time.time())
            sent += j - i
        k_rep += 1
    log(f"lsl player: sent {sent} samples of stream {name!r} ({rate_factor:g}x, bursts of {burst})")
    time.sleep(0.5)  # let the last chunk leave before the outlet is destroyed
    return sent


class WindowSource:
    """Resolve one LSL NIRS stream, check its channels, and yield the training-grid windows of it."""

    def __init__(self, name: str = DEFAULT_NAME, spec: FeatureSpec = DEFAULT_SPEC, hop: int = 5,
                 resolve_timeout_s: float = 10.0, max_gap_s: float = 2.0, rate: float = 1.0):
        """``rate``: how much faster than real time the stream's timestamps run (1 for a device;
        a player at 10x stamps recorded time), for ``clock`` (stream time -> loop clock)."""
        pylsl = _pylsl()
        self.spec, self.name = spec, name
        found = [s for s in pylsl.resolve_byprop("name", name, timeout=resolve_timeout_s) if s.type() == STREAM_TYPE]
        if not found:
            visible = [f"{s.name()} ({s.type()})" for s in pylsl.resolve_streams(wait_time=1.0)]
            raise StreamNotFound(f"no LSL stream named {name!r} of type {STREAM_TYPE!r} within {resolve_timeout_s:g} s; "
                           f"visible: {visible or 'none'}")
        self.inlet = pylsl.StreamInlet(found[0], max_buflen=60, recover=True)
        info = self.inlet.info(timeout=resolve_timeout_s)
        labels = stream_channels(info)
        expected = list(spec.channels)
        if info.channel_count() != len(expected) or labels != expected:
            raise LslError(f"LSL stream {name!r} offers {info.channel_count()} channels {labels}; the decoder's "
                           f"feature spec {spec.spec_id} expects {len(expected)} channels {expected}")
        self.windower = OnlineWindower(spec, hop, max_gap_s)
        self.samples = self.clock_errors = 0
        self.offset = 0.0  # remote LSL clock -> ours (time_correction)
        self.clock = StreamClock(rate, max_gap_s)  # our LSL clock -> the loop clock (system time)

    @property
    def gaps(self) -> int:
        return self.windower.gaps

    def poll(self, timeout_s: float = 0.2) -> list[WindowOut]:
        """Windows completed by the samples that arrived within ``timeout_s`` (on the local LSL clock)."""
        chunk, ts = self.inlet.pull_chunk(timeout=timeout_s, max_samples=1024)
        if not ts:
            return []
        try:
            self.offset = self.inlet.time_correction(timeout=1.0)
        except Exception:  # pylsl's TimeoutError / LostError while the outlet is away: keep the last estimate
            self.clock_errors += 1
        self.samples += len(ts)
        t = np.asarray(ts) + self.offset
        self.clock.observe(t, time.time())
        return self.windower.push(t, np.asarray(chunk, dtype=np.float64))

    def close(self) -> None:
        self.inlet.close_stream()


def player_parameters(argv: list[str]) -> dict:
    """The player's settings from ROS-style arguments (``--ros-args --params-file F -p name:=value``),
    so the graph launchers start it like a node; errors name the file or parameter."""

    values = {k: d for k, (_, d, _) in PLAYER_PARAMETERS.items()}
    node, given = "lsl_player", {}
    args = argv[argv.index("--ros-args") + 1:] if "--ros-args" in argv else []
    i = 0
    while i < len(args):
        a = args[i]
        if a == "--params-file" and i + 1 < len(args):
            try:
                doc = yaml.safe_load(Path(args[i + 1]).read_text()) or {}
            except (OSError, yaml.YAMLError) as exc:
                raise SystemExit(f"lsl_player: --params-file {args[i + 1]}: {exc}") from None
            for section in ("/**", "lsl_player", "/lsl_player"):
                params = (doc.get(section) or {}).get("ros__parameters") or {}
                given.update({k: v for k, v in params.items() if k in PLAYER_PARAMETERS or section.endswith("lsl_player")})
            i += 2
        elif a == "-p" and i + 1 < len(args):
            k, _, v = args[i + 1].partition(":=")
            given[k] = yaml.safe_load(v)
            i += 2
        elif a == "-r" and i + 1 < len(args):
            if args[i + 1].startswith("__node:="):
                node = args[i + 1].split(":=", 1)[1]
            i += 2
        else:
            i += 1
    for k, v in given.items():
        if k not in PLAYER_PARAMETERS:
            raise SystemExit(f"lsl_player: unknown parameter {k!r}; known: {', '.join(PLAYER_PARAMETERS)}")
        typ = PLAYER_PARAMETERS[k][0]
        try:
            values[k] = typ(v) if not (typ is int and isinstance(v, float)) else int(v)
        except (TypeError, ValueError):
            raise SystemExit(f"lsl_player: parameter {k!r} must be {typ.__name__}, got {v!r}") from None
    try:  # the section's own rules, as the command line applies them
        LslPlayerConfig(**values).validate()
    except ConfigError as exc:
        raise SystemExit(f"lsl_player: {exc}") from None
    values["node"] = node
    return values


def player_main(argv: list[str] | None = None) -> int:
    """The `lsl_player` executable: stream one session as set in a parameters file (see PLAYER_PARAMETERS)."""

    argv = sys.argv[1:] if argv is None else argv
    p = player_parameters(argv)
    if not p["dataset_dir"]:
        print("lsl_player: parameter 'dataset_dir' is empty: the dataset whose session to stream", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    cond = "RW" if p["interaction_task"] == "passive" else "RP"
    try:
        return _play_session(p["dataset_dir"], p["participant"], cond, p["stream_name"], p["rate_factor"],
                             p["burst"], p["wait_for_consumer_s"], p["repeat"], channel_map=p["channel_map"])
    except KeyboardInterrupt:
        return 0


def _recorded_samples(dataset: str, participant: str, condition: str, channel_map: str = ""):
    """(times, values, what, channels) of the session to stream: a dataset's FilteredData session, or
    the NIRS stream of an XDF or SNIRF file through its channel map (data/recordings.py; samples of NaN and
    flat stretches go out as NaN); None after printing why not."""
    if dataset.lower().endswith((".xdf", ".snirf")):
        try:
            rec = read_recording("xdf" if dataset.lower().endswith(".xdf") else "snirf", dataset,
                                 channel_map=channel_map)
        except RecordingError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return None
        for note in rec.notes:
            print(note, flush=True)
        values = rec.values.copy()
        if rec.bad is not None:
            values[rec.bad] = np.nan  # streamed as NaN, as a device marks a bad sample: the window source's gap
        return rec.times, values, rec.summary, rec.channels

    ds = load_dataset(dataset)
    pid = participant.zfill(3)
    ses = [s for s in ds.sessions if s.participant == pid and s.condition == condition]
    if not ses:
        print(f"error: {dataset}: no FilteredData session {pid}_{condition}; have "
              f"{sorted(s.key for s in ds.sessions)}", file=sys.stderr)
        return None
    return ses[0].times, ses[0].values, f"{pid}_{condition} of {dataset}", DEFAULT_SPEC.channels


def _play_session(dataset: str, participant: str, condition: str, name: str, rate: float, burst: int,
                  wait_s: float, repeat: int, push_log: str | None = None, channel_map: str = "") -> int:
    got = _recorded_samples(dataset, participant, condition, channel_map)
    if got is None:
        return 2
    times, values, what, channels = got
    print(f"lsl player: streaming {what} as {name!r} at {rate:g}x "
          f"({'until stopped' if repeat == 0 else f'{repeat} time(s)'})", flush=True)
    log_file = open(push_log, "w", buffering=1) if push_log else None  # noqa: SIM115 - closed below; line-buffered
    on_push = (lambda ts, wall: log_file.write(f"{float(ts)!r},{float(wall)!r}\n")) if log_file else None
    try:
        play(times, values, name, channels=channels, rate_factor=rate, burst=burst, wait_s=wait_s, repeat=repeat,
             log=lambda text: print(text, flush=True), on_push=on_push)
    finally:
        if log_file:
            log_file.close()
    return 0


def _main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="neuroloop_nodes.sources.lsl", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    pl = sub.add_parser("play", help="stream one recorded FilteredData session, or an XDF or SNIRF file's NIRS "
                                     "channels, as an LSL outlet")
    pl.add_argument("dataset", help="a dataset directory (fNIRS2RL layout), or an .xdf or .snirf file")
    add_config_options(pl, LslPlayerConfig, "the player (the lsl_player node's parameters)", skip=("dataset_dir",))
    pl.add_argument("--push-log", help="write 'LSL timestamp of a burst's last sample,wall time pushed' per burst")
    ls = sub.add_parser("list", help="list the LSL streams visible from here")
    ls.add_argument("--decoder", help="also check each stream against this decoder artifact's feature spec")
    ls.add_argument("--wait", type=float, default=2.0, help="seconds to listen for streams")
    a = p.parse_args(argv)
    if a.cmd == "list":
        return list_streams(a.decoder, a.wait)
    try:
        c = config_from_options(a, LslPlayerConfig)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return _play_session(a.dataset, c.participant, "RW" if c.interaction_task == "passive" else "RP", c.stream_name,
                         c.rate_factor, c.burst, c.wait_for_consumer_s, c.repeat, a.push_log, c.channel_map)


def stream_channels(info) -> list[str]:
    """The channel labels a stream declares (desc/channels/channel/label)."""
    labels, ch = [], info.desc().child("channels").child("channel")
    while not ch.empty():
        labels.append(ch.child_value("label"))
        ch = ch.next_sibling()
    return labels


def list_streams(decoder: str | None = None, wait_s: float = 2.0, out=print) -> int:
    """Print the LSL streams visible with this process's configuration: name, type, channels, rate,
    host, and whether each matches the feature spec (the decoder artifact's, or the default)."""
    pylsl = _pylsl()
    spec, whose = DEFAULT_SPEC, "the default feature spec"
    if decoder:
        try:
            _, meta = read_artifact_meta(decoder)
            spec = FeatureSpec.from_dict(meta["feature_spec"])
        except (OSError, ValueError, KeyError) as exc:
            out(f"error: --decoder {decoder}: {exc}")
            return 2
        whose = f"decoder {decoder}"
    out(f"LSL configuration: {os.environ.get('LSLAPICFG')}")
    streams = pylsl.resolve_streams(wait_time=wait_s)
    if not streams:
        out("no LSL streams visible")
        return 0
    out(f"{len(streams)} stream(s); matched against {whose} ({spec.spec_id}: {len(spec.channels)} channels "
        f"{', '.join(spec.channels)})")
    for s in streams:
        rate = "irregular" if s.nominal_srate() == pylsl.IRREGULAR_RATE else f"{s.nominal_srate():g} Hz"
        try:
            inlet = pylsl.StreamInlet(s)
            labels = stream_channels(inlet.info(timeout=2.0))
            inlet.close_stream()
        except Exception as exc:  # noqa: BLE001 - a stream that vanished between resolve and open
            labels = [f"<unreadable: {exc}>"]
        ok = s.type() == STREAM_TYPE and s.channel_count() == len(spec.channels) and labels == list(spec.channels)
        why = "matches" if ok else (f"does not match: type {s.type()!r} (expected {STREAM_TYPE!r}), "
                                    f"{s.channel_count()} channels {labels} (expected {list(spec.channels)})")
        out(f"  {s.name()}\ttype {s.type()}\t{s.channel_count()} ch\t{rate}\thost {s.hostname()}\t"
            f"source_id {s.source_id()}\t{why}")
    return 0


def main(argv=None) -> int:
    """``./nl lsl``: one line, not a traceback, for a wrong input (exit 2) or Ctrl-C (exit 130)."""
    try:
        return _main(argv)
    except (DataFormatError, ConfigError, LslError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("stopped (Ctrl-C)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
