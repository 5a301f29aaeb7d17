"""The fNIRS replay node's parameters (nodes/fnirs_replay_node.py: what each source does), ROS-free so
that the configuration tests and `neuroloop-prepare` read them without ROS."""

from __future__ import annotations

from dataclasses import dataclass, field

from neuroloop_nodes.agent.config import FeedbackConfig
from neuroloop_nodes.configbase import ConfigError, ConfigSection, check_choice, check_enum, check_path, check_range
from neuroloop_nodes.defaults import (GRANULARITY, HAEMODYNAMIC_DELAY_S, INTERACTION_TASK, MAX_LAG_S, PARTICIPANTS,
                                      PARTICIPANT_DRIVE, PARTICIPANT_STRIDE_STEPS, XDF_STREAM)
from neuroloop_nodes.types import PARTICIPANT_DRIVES, Granularity, InteractionTask

SOURCES = ("dataset", "bag", "lsl", "xdf", "snirf")
# The node reads only the loop-wide feedback.mode; the rules are the learner's.
EXCLUDED = ("feedback.credit", "feedback.spread_steps", "feedback.wait_s")


@dataclass
class FnirsReplayNodeConfig(ConfigSection):
    source: str = "dataset"  # dataset | bag | lsl | xdf | snirf
    recording: str = ""  # source = xdf | snirf: the recording file to replay
    xdf_stream: str = XDF_STREAM  # source = xdf: the NIRS stream's name ("" = the one stream of type NIRS)
    channel_map: str = ""  # source = snirf (needed) | xdf: YAML {channels: {feature channel: the file's channel, e.g. 'S1_D1 hbo'}}; its names are the montage
    decoder_artifact: str = ""  # source = xdf | snirf | lsl: the decoder the windows go to: its montage (lsl: the stream's channels); a recording of another montage, unit or scale is refused ("" = the default montage, not checked)
    dataset_dir: str = ""  # source = dataset: a dataset directory in the fNIRS2RL layout
    bag: str = ""  # source = bag: a recorded bag directory (or .mcap file)
    interaction_task: str = INTERACTION_TASK  # which recordings: passive | active | pooled (loop-wide)
    participants: str = PARTICIPANTS  # "all" or comma-separated ids, e.g. "001,004"
    rate_factor: float = 1.0  # 1 = recorded pace, 100 = 100x faster, 0 = as fast as the decoder keeps up; lsl: the stream's pace (1 = a device)
    max_inflight_windows: int = 200  # rate_factor 0: windows published but not yet decoded
    window_stride: int = 1  # grid samples between window ends (1 = every 1/5.2 s)
    max_lag_s: float = MAX_LAG_S  # a step takes the nearest window within this lag (recording time), else none
    publish_demonstrations: bool = True  # publish the replayed participants' demonstrations, aligned to windows
    wait_for_subscribers_s: float = 60.0  # wait this long for the nodes below to subscribe
    wait_for_nodes: str = "decoder,learner,sim"  # start streaming once these are up (comma-separated; "" = at once)
    # loop-wide feedback.mode: not off, the simulated participant (source dataset) watches the robot's online
    # episodes and sends its windows about them (a live source's windows are about them anyway)
    feedback: FeedbackConfig = field(default_factory=FeedbackConfig)
    participant: str = ""  # whose recorded windows the simulated participant sends ("" = first replayed); lsl: the name its windows carry ("" = live)
    granularity: str = GRANULARITY  # simulated participant: which label (binary | ternary | continuous) selects the window (loop-wide)
    participant_stride_steps: int = PARTICIPANT_STRIDE_STEPS  # one window per this many executed steps (and the last step)
    participant_model: str = "recorded"  # simulated participant: recorded (a recorded window of the action's label) | causal (generator v3's response to what it saw)
    haemodynamic_delay_s: float = HAEMODYNAMIC_DELAY_S  # recording-time delay from action to window end
    participant_drive: str = PARTICIPANT_DRIVE  # participant_model causal: reacts to the action error and the events (both), or one alone (action | events)
    seed: int = 0  # seed of the simulated participant's window choice (loop-wide)
    lsl_stream: str = "NeuroLoop-fNIRS"  # source = lsl: the LSL stream's name (type NIRS)
    lsl_resolve_timeout_s: float = 60.0  # source = lsl: wait this long for the stream
    lsl_hop: int = 5  # source = lsl: grid samples between window ends
    lsl_max_gap_s: float = 2.0  # source = lsl: a longer gap in the samples ends a segment (counted)
    live_match_wait_s: float = 2.0  # source = lsl: a window waits this long (loop time) for the online step it reacts to
    lsl_poll_period_s: float = 0.02  # source = lsl: how often to take the samples that arrived (adds at most this latency)

    def validate(self) -> None:
        check_choice("source", self.source, tuple(SOURCES))
        if self.source in ("xdf", "snirf"):
            check_path("recording", self.recording, f"the {self.source} file that source {self.source} replays")
        if self.source == "snirf":
            check_path("channel_map", self.channel_map,
                       "the YAML file that maps each feature channel to a SNIRF channel (source snirf)")
        if self.source == "xdf" and self.channel_map:
            check_path("channel_map", self.channel_map, "the YAML file that maps each feature channel to an XDF channel")
        check_enum("interaction_task", self.interaction_task, InteractionTask)
        check_enum("granularity", self.granularity, Granularity)
        for name in ("rate_factor", "max_lag_s", "haemodynamic_delay_s", "wait_for_subscribers_s",
                     "lsl_resolve_timeout_s", "lsl_max_gap_s", "live_match_wait_s"):
            check_range(name, getattr(self, name), 0)
        for name in ("max_inflight_windows", "window_stride", "participant_stride_steps", "lsl_hop"):
            check_range(name, getattr(self, name), 1)
        check_range("lsl_poll_period_s", self.lsl_poll_period_s, 0, lo_open=True)
        if self.source == "lsl":
            check_range("rate_factor", self.rate_factor, 0, lo_open=True, hint="with source: lsl, the stream's pace; "
                        "1 for a device")
        check_choice("participant_model", self.participant_model, ("recorded", "causal"))
        check_choice("participant_drive", self.participant_drive, PARTICIPANT_DRIVES)
        if self.participant_drive != "both" and self.participant_model != "causal":
            raise ConfigError(f"parameter 'participant_drive' is {self.participant_drive!r}: only participant_model "
                              "causal has a drive")
        if self.feedback.on and self.source not in ("dataset", "lsl"):
            raise ConfigError(f"parameter 'feedback.mode' is {self.feedback.mode!r} but source {self.source} sends no "
                              "window about the robot's online episodes: the simulated participant needs source "
                              "dataset, live windows source lsl; or set feedback.mode off")

    @property
    def simulated_participant(self) -> bool:
        """The simulated participant watches the robot: online feedback on, recorded windows to draw from."""
        return self.feedback.on and self.source == "dataset"
