"""fNIRS replay node: publishes the windows of whichever source its parameters name.

Sources (``neuroloop_nodes/sources/``, ROS-free; this node only paces, converts and publishes):

- ``source: dataset``: a dataset directory in the fNIRS2RL layout (sources/recorded.py),
  windows at the recorded pace x ``rate_factor`` (0 = as fast as the decoder keeps up, at
  most ``max_inflight_windows`` undecoded), each demonstration Episode before its windows,
  naming per step the window whose feedback belongs to it (data/alignment.py: the window
  whose last sample is nearest, within ``max_lag_s``; the offline cross-fitting's rule);
- ``source: bag``: a recorded bag's windows and demonstrations, raw CDR, at its pace;
- ``source: xdf`` / ``source: snirf``: a lab's own recording (sources/files.py): the NIRS stream
  of a LabRecorder XDF file (channels matched by label) or a SNIRF file's haemoglobin (channels
  mapped by ``snirf_channel_map``), at the recorded pace; XDF markers and SNIRF annotations are
  published as task events on ``fnirs/markers`` (std_msgs/String) when their time comes;
- ``source: lsl``: a live LSL stream (sources/lsl.py: a device, or ``lsl_player``), cut into
  windows as samples arrive; each window names the online episode and step it reacts to (the
  step nearest to its end minus ``haemodynamic_delay_s``, on the loop clock; sources/live.py),
  so the learner gives its feedback to that action as it does for a simulated participant's;
- ``simulated_participant: true`` (with ``source: dataset``; sources/participant.py): labels
  the robot's online actions and, after ``haemodynamic_delay_s`` (recording time, divided by
  rate_factor), publishes a recorded window of that label naming the episode and step;
  ``participant_model: causal`` (a generator-v3 dataset): the participant's own modelled fNIRS,
  driven only by what it has seen of the robot so far, cut into windows (sources/participant.py).
"""

from __future__ import annotations

import heapq
import sys
import time
from dataclasses import dataclass

import numpy as np
from rclpy.node import Node

from neuroloop_msgs.msg import Episode, FnirsWindow, NeuralFeedback
from neuroloop_nodes.configbase import ConfigError, ConfigSection, check_choice
from neuroloop_nodes.nodes.common import declare_config, run_node
from neuroloop_nodes.nodes.convert import MessageError, episode_to_msg, msg_to_episode, window_to_msg
from neuroloop_nodes.nodes.qos import TOPIC_DEMONSTRATIONS, TOPIC_EPISODES, TOPIC_FEEDBACK, TOPIC_WINDOWS, TRAINING_DATA

SOURCES = ("dataset", "bag", "lsl", "xdf", "snirf")
TOPIC_MARKERS = "fnirs/markers"


@dataclass
class FnirsReplayNodeConfig(ConfigSection):
    source: str = "dataset"  # dataset | bag | lsl | xdf | snirf
    recording: str = ""  # source = xdf | snirf: the recording file to replay
    xdf_stream: str = ""  # source = xdf: the NIRS stream's name ("" = the one stream of type NIRS)
    snirf_channel_map: str = ""  # source = snirf: YAML {channels: {feature channel: SNIRF channel, e.g. 'S1_D1 hbo'}}
    dataset_dir: str = ""  # source = dataset: a dataset directory in the fNIRS2RL layout
    bag: str = ""  # source = bag: a recorded bag directory (or .mcap file)
    interaction_task: str = "passive"  # which recordings: passive | active | pooled (loop-wide)
    participants: str = "all"  # "all" or comma-separated ids, e.g. "001,004"
    rate_factor: float = 1.0  # 1 = recorded pace, 100 = 100x faster, 0 = as fast as the decoder keeps up; lsl: the stream's pace (1 = a device)
    max_inflight_windows: int = 200  # rate_factor 0: windows published but not yet decoded
    window_stride: int = 1  # grid samples between window ends (1 = every 1/5.2 s)
    max_lag_s: float = 0.5  # a step takes the nearest window within this lag (recording time), else none
    publish_demonstrations: bool = True  # publish the replayed participants' demonstrations, aligned to windows
    wait_for_subscribers_s: float = 60.0  # wait this long for the nodes below to subscribe
    wait_for_nodes: str = "decoder,learner,sim"  # start streaming once these are up (comma-separated; "" = at once)
    simulated_participant: bool = False  # label the robot's online actions and send a recorded window of that label
    participant: str = ""  # whose recorded windows the simulated participant sends ("" = first replayed); lsl: the name its windows carry ("" = live)
    granularity: str = "ternary"  # simulated participant: which label (binary | ternary | continuous) selects the window (loop-wide)
    participant_stride_steps: int = 10  # one window per this many executed steps (and the last step)
    participant_model: str = "recorded"  # simulated participant: recorded (a recorded window of the action's label) | causal (generator v3's response to what it saw)
    haemodynamic_delay_s: float = 5.0  # recording-time delay from action to window end
    seed: int = 0  # seed of the simulated participant's window choice (loop-wide)
    lsl_stream: str = "NeuroLoop-fNIRS"  # source = lsl: the LSL stream's name (type NIRS)
    lsl_resolve_timeout_s: float = 60.0  # source = lsl: wait this long for the stream
    lsl_hop: int = 5  # source = lsl: grid samples between window ends
    lsl_max_gap_s: float = 2.0  # source = lsl: a longer gap in the samples ends a segment (counted)
    live_match_wait_s: float = 2.0  # source = lsl: a window waits this long (loop time) for the online step it reacts to
    lsl_poll_period_s: float = 0.02  # source = lsl: how often to take the samples that arrived (adds at most this latency)

    def validate(self) -> None:
        check_choice("source", self.source, tuple(SOURCES))
        if self.source in ("xdf", "snirf") and not self.recording:
            raise ConfigError(f"parameter 'recording' is empty: source {self.source} replays that file")
        if self.source == "snirf" and not self.snirf_channel_map:
            raise ConfigError("parameter 'snirf_channel_map' is empty: source snirf needs the YAML file that maps each "
                              "feature channel to a SNIRF channel")
        if self.interaction_task not in ("passive", "active", "pooled"):
            raise ConfigError(f"parameter 'interaction_task' must be passive, active or pooled, got {self.interaction_task!r}")
        if self.granularity not in ("binary", "ternary", "continuous"):
            raise ConfigError(f"parameter 'granularity' must be binary, ternary or continuous, "
                              f"got {self.granularity!r}")
        for name in ("rate_factor", "max_lag_s", "haemodynamic_delay_s", "wait_for_subscribers_s",
                     "lsl_resolve_timeout_s", "lsl_max_gap_s", "live_match_wait_s", "lsl_poll_period_s"):
            if getattr(self, name) < 0:
                raise ConfigError(f"parameter '{name}' must be >= 0, got {getattr(self, name)}")
        for name in ("max_inflight_windows", "window_stride", "participant_stride_steps", "lsl_hop"):
            if getattr(self, name) < 1:
                raise ConfigError(f"parameter '{name}' must be >= 1, got {getattr(self, name)}")
        if self.lsl_poll_period_s <= 0:
            raise ConfigError(f"parameter 'lsl_poll_period_s' must be > 0, got {self.lsl_poll_period_s}")
        if self.source == "lsl" and self.rate_factor <= 0:
            raise ConfigError(f"parameter 'rate_factor' must be > 0 with source: lsl (the stream's pace; "
                              f"1 for a device), got {self.rate_factor}")
        check_choice("participant_model", self.participant_model, ("recorded", "causal"))
        if self.simulated_participant and self.source != "dataset":
            raise ConfigError("parameter 'simulated_participant' needs source: dataset (recorded windows to draw from)")


FINISHED_PERIOD_S = 0.05  # timer period once the recorded stream is done


class FnirsReplayNode(Node):
    def __init__(self) -> None:
        super().__init__("fnirs_replay")
        self.config = c = declare_config(self, FnirsReplayNodeConfig)
        self.windows_pub = self.create_publisher(FnirsWindow, TOPIC_WINDOWS, TRAINING_DATA)
        self.demos_pub = self.create_publisher(Episode, TOPIC_DEMONSTRATIONS, TRAINING_DATA)
        fb_sub = self.create_subscription(NeuralFeedback, TOPIC_FEEDBACK, self.feedback_callback, TRAINING_DATA)
        self._feedback_topic = fb_sub.topic_name  # fully qualified, as the graph queries name it
        self.last_decoded = -1
        self.published_windows = 0
        self.participant = None
        self.lsl = self.live = self.lsl_deadline = None
        if c.source == "lsl":
            from neuroloop_nodes.sources.live import LiveMatcher

            self.schedule = None
            self.live = LiveMatcher(c.haemodynamic_delay_s / c.rate_factor, c.max_lag_s / c.rate_factor,
                                    c.live_match_wait_s)
            self.next_window_index, self.n_demos = 0, 0
            summary = f"LSL stream {c.lsl_stream!r} (opened once the graph is up)"
        else:
            self.schedule = self._schedule()
            self.next_window_index, self.n_demos = self.schedule.n_windows, self.schedule.n_demos
            summary = f"{len(self.schedule.events)} events to replay ({self.schedule.summary})"
        if c.simulated_participant and c.participant_model == "causal":
            self.participant = self._causal_participant()
        elif c.simulated_participant:
            from neuroloop_nodes.sources.participant import SimulatedParticipant

            self.participant = SimulatedParticipant(self.schedule.window_sets, self.schedule.demos, c.granularity,
                                                    c.participant, c.participant_stride_steps, c.seed,
                                                    self.schedule.synthetic)
        self.pending: list = []  # simulated participant: (due wall time, order, window)
        if c.simulated_participant or self.live is not None:
            self.create_subscription(Episode, TOPIC_EPISODES, self.online_episode_callback, TRAINING_DATA)
        self.pacer = None
        self.t_wait = time.monotonic()
        # recorded sources pace events to 5 ms; polling a live stream that often costs a fifth of a core
        self.timer = self.create_timer(c.lsl_poll_period_s if self.live is not None else 0.005, self.stream_callback)
        self.get_logger().info(f"ready: {summary}" + (", simulated participant on" if c.simulated_participant else ""))

    def _causal_participant(self):
        import json
        from pathlib import Path

        from neuroloop_nodes.data.loader import SYNTHETIC_MARKER
        from neuroloop_nodes.sources.participant import CausalParticipant, clock_after_recording

        c = self.config
        marker_path = Path(c.dataset_dir) / SYNTHETIC_MARKER
        if not marker_path.is_file():
            raise ConfigError(f"parameter 'participant_model' is causal but {marker_path} does not exist: the causal "
                              "participant needs a generator-v3 dataset (`./nl decoders generate DIR --preset v3`)")
        from neuroloop_nodes.data.features import WindowSet

        ws = WindowSet.concat(self.schedule.window_sets) if self.schedule.window_sets else None
        pid = (c.participant or "001").zfill(3)
        mine = ws.end_time[ws.participant == pid] if ws is not None else np.zeros(0)
        return CausalParticipant(json.loads(marker_path.read_text()), self.schedule.demos, pid,
                                 c.participant_stride_steps, c.seed, ws.spec if ws is not None else None,
                                 c.haemodynamic_delay_s, "RP" if c.interaction_task == "active" else "RW",
                                 where=str(marker_path), t0=clock_after_recording(mine))

    def _schedule(self):
        from neuroloop_nodes.sources.recorded import bag_schedule, dataset_schedule

        c, warn = self.config, self.get_logger().warning
        if c.source in ("xdf", "snirf"):
            from neuroloop_nodes.sources.files import file_schedule

            from std_msgs.msg import String

            self.markers_pub = self.create_publisher(String, TOPIC_MARKERS, TRAINING_DATA)
            return file_schedule(c.source, c.recording, c.participant, c.window_stride, c.xdf_stream,
                                 c.snirf_channel_map, log=warn)
        if c.source == "dataset":
            return dataset_schedule(c.dataset_dir, c.interaction_task, c.participants, c.window_stride, c.max_lag_s,
                                    c.publish_demonstrations, warn)
        from neuroloop_nodes.recording.msgdefs import MessageDefinitions

        return bag_schedule(c.bag, MessageDefinitions().type_hash, warn)

    # -- when to start ---------------------------------------------------------------------------------
    def _matched(self) -> bool:
        """Every node named in wait_for_nodes is up, and the consumers subscribe.

        A node counts as up once it has created its subscriptions (our nodes
        do that last in their constructors, after the slow imports and model
        loading), so the stream does not compete with their start-up. A bare
        subscription count is not enough: the recorder subscribes to
        everything and would start the stream before the decoder is up.
        """
        names = [n.strip() for n in self.config.wait_for_nodes.split(",") if n.strip()]
        present = dict(self.get_node_names_and_namespaces())
        for n in names:
            if n not in present or not self.get_subscriber_names_and_types_by_node(n, present[n]):
                return False
        def subscribed(topic: str, node: str) -> bool:
            return any(i.node_name == node for i in self.get_subscriptions_info_by_topic(topic))
        if "decoder" in names and not subscribed(self.windows_pub.topic_name, "decoder"):
            return False
        if "learner" in names and self.n_demos and not subscribed(self.demos_pub.topic_name, "learner"):
            return False
        # The learner must also see the windows and the decoder's feedback from the first one: a feedback
        # published before the two matched waits in the decoder's history until they do (bench_loop
        # measured every window of a 3-s replay arriving 3.7-4.6 s late without this check).
        if "learner" in names and not (subscribed(self.windows_pub.topic_name, "learner")
                                       and subscribed(self._feedback_topic, "learner")):
            return False
        if "decoder" in names and "learner" in names and not any(
                i.node_name == "decoder" for i in self.get_publishers_info_by_topic(self._feedback_topic)):
            return False
        return True

    def _ready_to_stream(self) -> bool:
        if self.t_wait is None:
            return True
        if not self._matched():
            if time.monotonic() - self.t_wait < self.config.wait_for_subscribers_s:
                return False
            self.get_logger().warning("no decoder/learner matched; streaming anyway")
        self.t_wait = None
        return True

    # -- streaming -------------------------------------------------------------------------------------
    def stream_callback(self) -> None:
        self._flush_participant()
        if not self._ready_to_stream():
            return
        if self.live is not None:
            return self._stream_live()
        c = self.config
        if self.pacer is None:
            from neuroloop_nodes.sources.recorded import Pacer

            self.pacer = Pacer(self.schedule.events, c.rate_factor, c.max_inflight_windows)
            self.t0_wall = time.monotonic()
        if self.pacer.done:
            return
        for kind, payload in self.pacer.due(time.monotonic() - self.t0_wall, self.published_windows - (self.last_decoded + 1)):
            self._publish(kind, payload)
        if self.pacer.done:
            self.get_logger().info(f"replay finished: {self.published_windows} windows, {self.n_demos} demonstrations")
            # only the simulated participant is left: a 5 ms timer's executor overhead alone took
            # 30 % of a core for the rest of the run; its windows wait 5 s of recording time anyway
            self.timer.cancel()
            self.timer = self.create_timer(FINISHED_PERIOD_S, self.stream_callback)

    def _stream_live(self) -> None:
        """Open the LSL stream once the graph is up (a player waits for its inlet), then publish its windows."""
        c = self.config
        if self.lsl is None:
            from neuroloop_nodes.data.features import DEFAULT_SPEC
            from neuroloop_nodes.sources.lsl import LslError, StreamNotFound, WindowSource

            if self.lsl_deadline is None:
                self.lsl_deadline = time.monotonic() + c.lsl_resolve_timeout_s
            try:  # in slices of at most 1 s, so a stop request is seen while the stream is not there yet
                self.lsl = WindowSource(c.lsl_stream, DEFAULT_SPEC, c.lsl_hop,
                                        max(0.1, min(1.0, self.lsl_deadline - time.monotonic())),
                                        c.lsl_max_gap_s, c.rate_factor)
            except StreamNotFound as exc:
                if time.monotonic() < self.lsl_deadline:
                    return
                raise ConfigError(f"parameter 'lsl_stream': {exc} (waited lsl_resolve_timeout_s = "
                                  f"{c.lsl_resolve_timeout_s:g} s)") from None
            except LslError as exc:
                raise ConfigError(f"parameter 'lsl_stream': {exc}") from None
            self.get_logger().info(f"LSL stream {c.lsl_stream!r} open: {len(DEFAULT_SPEC.channels)} channels, "
                                   f"windows every {c.lsl_hop} grid samples")
            self.gaps_logged = 0
        from neuroloop_nodes.sources.base import WindowOut

        now = time.time()
        for lw in self.lsl.poll(0.0):
            w = WindowOut(self.next_window_index, lw.end_time, lw.samples, lw.features, self.lsl.spec, "live",
                          participant=c.participant or "live")
            self.next_window_index += 1
            self.live.add_window(w, self.lsl.clock.to_loop(lw.end_time), now)
        for w in self.live.ready(now):
            self._publish_window(w)
        if self.lsl.gaps != self.gaps_logged:
            self.gaps_logged = self.lsl.gaps
            self.get_logger().warning(f"LSL stream {c.lsl_stream!r}: a gap in the samples ended a segment "
                                      f"({self.lsl.gaps} so far; no window spans one)")

    def _publish(self, kind: str, payload) -> None:
        if kind == "window":
            self._publish_window(payload)
        elif kind == "demo":
            ep, idx = payload
            msg = episode_to_msg(ep, Episode, stamp=self.get_clock().now().to_msg())
            msg.window_indices = [int(v) for v in idx]
            msg.sequence_index, msg.sequence_length = self._demo_seq, self.n_demos
            self._demo_seq += 1
            self.demos_pub.publish(msg)
        elif kind == "marker":
            from std_msgs.msg import String

            self.markers_pub.publish(String(data=str(payload)))
        elif kind == "window_raw":
            self.windows_pub.publish(payload)
            self.published_windows += 1
        elif kind == "demo_raw":
            self.demos_pub.publish(payload)

    _demo_seq = 0

    def _publish_window(self, w) -> None:
        """Stamp on the loop clock as it goes out (the recording's time is in recording_stamp)."""
        self.windows_pub.publish(window_to_msg(w, FnirsWindow, self.get_clock().now().to_msg()))
        self.published_windows += 1

    def feedback_callback(self, msg: NeuralFeedback) -> None:
        self.last_decoded = max(self.last_decoded, int(msg.window_index))

    # -- online episodes: the simulated participant reacts; live windows are matched to them ------------
    def online_episode_callback(self, msg: Episode) -> None:
        try:
            ep = msg_to_episode(msg)
        except MessageError as exc:
            self.get_logger().warning(f"ignoring a malformed online episode: {exc}")
            return
        if self.live is not None:
            if ep.step_times is not None:
                self.live.add_episode(ep.episode_id, ep.step_times)
            return
        c = self.config
        delay = c.haemodynamic_delay_s / c.rate_factor if c.rate_factor > 0 else 0.0
        due = time.monotonic() + delay
        windows = self.participant.react(ep, self.next_window_index)
        self.next_window_index += len(windows)
        for w in windows:
            heapq.heappush(self.pending, (due, w.index, w))

    def _flush_participant(self) -> None:
        now = time.monotonic()
        while self.pending and self.pending[0][0] <= now:
            _, _, w = heapq.heappop(self.pending)
            self._publish_window(w)

    def close(self) -> None:
        if self.lsl is not None:
            self.get_logger().info(f"LSL: {self.lsl.samples} samples, {self.live.matched} windows matched to "
                                   f"online steps, {self.live.unmatched} not, {self.lsl.gaps} gaps")
            self.lsl.close()


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(FnirsReplayNode, args))


if __name__ == "__main__":
    main()
