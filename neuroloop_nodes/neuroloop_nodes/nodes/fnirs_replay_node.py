"""fNIRS replay node: publishes the windows of whichever source its parameters name.

Sources (``neuroloop_nodes/sources/``, ROS-free; this node only paces, converts and publishes):

- ``source: dataset``: a dataset in the fNIRS2RL layout (sources/recorded.py) at the recorded pace
  x ``rate_factor`` (0 = as fast as the decoder keeps up), each demonstration before its windows,
  naming per step the window whose feedback belongs to it (data/alignment.py, within ``max_lag_s``);
- ``source: bag``: a recorded bag's windows and demonstrations, raw CDR, at its pace;
- ``source: xdf`` / ``source: snirf``: a lab's own recording (sources/files.py), at the recorded
  pace; its XDF markers or SNIRF annotations go out as task events on ``fnirs/markers``;
- ``source: lsl``: a live LSL stream (sources/lsl.py), cut into windows as samples arrive, each
  naming the online step it reacts to (``haemodynamic_delay_s`` before its end; sources/live.py);
- the loop-wide ``feedback.mode`` not off (with ``source: dataset``; sources/participant.py): a
  simulated participant reacts to the robot's online episodes with windows naming the episode and step, after ``haemodynamic_delay_s``:
  ``participant_model: causal`` (generator v3) renders the modelled fNIRS of what it has seen;
  ``recorded`` publishes a recorded window of the action's label.
"""

from __future__ import annotations

import sys
import time

from rclpy.node import Node

from neuroloop_msgs.msg import Episode, FnirsWindow, NeuralFeedback
from neuroloop_nodes.nodes.common import declare_config, run_node
from neuroloop_nodes.nodes.convert import MessageError, episode_to_msg, msg_to_episode, window_to_msg
from neuroloop_nodes.nodes.readiness import consumers_matched
from neuroloop_nodes.nodes.qos import TOPIC_DEMONSTRATIONS, TOPIC_EPISODES, TOPIC_FEEDBACK, TOPIC_WINDOWS, TRAINING_DATA
from neuroloop_nodes.sources.files import montage_of
from neuroloop_nodes.nodes.replay_params import EXCLUDED, FnirsReplayNodeConfig

TOPIC_MARKERS = "fnirs/markers"
FINISHED_PERIOD_S = 0.05  # timer period once the recorded stream is done


class FnirsReplayNode(Node):
    def __init__(self) -> None:
        super().__init__("fnirs_replay")
        self.config = c = declare_config(self, FnirsReplayNodeConfig, exclude=EXCLUDED)
        self.windows_pub = self.create_publisher(FnirsWindow, TOPIC_WINDOWS, TRAINING_DATA)
        self.demos_pub = self.create_publisher(Episode, TOPIC_DEMONSTRATIONS, TRAINING_DATA)
        fb_sub = self.create_subscription(NeuralFeedback, TOPIC_FEEDBACK, self.feedback_callback, TRAINING_DATA)
        self._feedback_topic = fb_sub.topic_name  # fully qualified, as the graph queries name it
        self.last_decoded, self._demo_seq = -1, 0
        self.published_windows = 0
        self.participant = None
        self.live = None
        if c.source == "lsl":
            # lazy: sources.lsl loads pandas; importing this module does not
            from neuroloop_nodes.sources.lsl import LiveFeed

            self.schedule = None
            self.live = LiveFeed(c.lsl_stream, c.lsl_hop, c.lsl_max_gap_s, c.rate_factor, c.lsl_resolve_timeout_s,
                                 c.haemodynamic_delay_s, c.max_lag_s, c.live_match_wait_s, c.participant,
                                 montage_of(c.decoder_artifact))
            self.next_window_index, self.n_demos = 0, 0
            summary = f"LSL stream {c.lsl_stream!r} (opened once the graph is up)"
        else:
            self.schedule = self._schedule()
            self.next_window_index, self.n_demos = self.schedule.n_windows, self.schedule.n_demos
            summary = f"{len(self.schedule.events)} events to replay ({self.schedule.summary})"
        if c.simulated_participant:
            # lazy: sources.participant loads pandas; importing this module does not
            from neuroloop_nodes.sources.participant import DelayedWindows, participant_for

            self.participant = DelayedWindows(participant_for(c, self.schedule))
        if c.simulated_participant or self.live is not None:
            self.create_subscription(Episode, TOPIC_EPISODES, self.online_episode_callback, TRAINING_DATA)
        self.pacer = None
        self.t_wait = time.monotonic()
        # recorded sources pace events to 5 ms; polling a live stream that often costs a fifth of a core
        self.timer = self.create_timer(c.lsl_poll_period_s if self.live is not None else 0.005, self.stream_callback)
        self.get_logger().info(f"ready: {summary}" + (", simulated participant on" if c.simulated_participant else ""))

    def _schedule(self):
        # lazy: sources.replay_schedule loads pandas; importing this module does not
        from neuroloop_nodes.sources.replay_schedule import schedule_for

        if self.config.source in ("xdf", "snirf"):  # their markers go out as task events
            # std_msgs only for a recording with task markers
            from std_msgs.msg import String

            self.markers_pub = self.create_publisher(String, TOPIC_MARKERS, TRAINING_DATA)
        return schedule_for(self.config, self.get_logger().warning)

    # -- when to start ---------------------------------------------------------------------------------
    def _matched(self) -> bool:
        return consumers_matched(self, self.config.wait_for_nodes, self.windows_pub.topic_name,
                                 self.demos_pub.topic_name, self._feedback_topic, self.n_demos)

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
            # lazy: sources.recorded loads pandas; importing this module does not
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
        if self.live.source is None:
            opened = self.live.open(time.monotonic())
            if opened is None:
                return
            self.get_logger().info(opened)
        windows, gap = self.live.poll(time.time())
        for w in windows:
            self._publish_window(w)
        if gap:
            self.get_logger().warning(gap)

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
            # std_msgs only for a recording with task markers
            from std_msgs.msg import String

            self.markers_pub.publish(String(data=str(payload)))
        elif kind == "window_raw":
            self.windows_pub.publish(payload)
            self.published_windows += 1
        elif kind == "demo_raw":
            self.demos_pub.publish(payload)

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
                self.live.matcher.add_episode(ep.episode_id, ep.step_times)
            return
        c = self.config
        delay = c.haemodynamic_delay_s / c.rate_factor if c.rate_factor > 0 else 0.0
        self.next_window_index += self.participant.react(ep, self.next_window_index, time.monotonic() + delay)

    def _flush_participant(self) -> None:
        for w in self.participant.due(time.monotonic()) if self.participant is not None else ():
            self._publish_window(w)

    def close(self) -> None:
        if self.live is not None and self.live.source is not None:
            self.get_logger().info(self.live.summary())
            self.live.close()


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(FnirsReplayNode, args))


if __name__ == "__main__":
    main()
