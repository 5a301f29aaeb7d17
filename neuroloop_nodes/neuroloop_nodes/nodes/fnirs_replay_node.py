"""fNIRS replay node: streams recorded 4-s windows and the aligned demonstrations.

Sources: a dataset directory in the fNIRS2RL layout (``source: dataset``) or
a recorded bag (``source: bag``, raw CDR republished). Pace: the recorded
pace scaled by ``rate_factor``, or, with ``rate_factor: 0``, as fast as the
decoder keeps up (at most ``max_inflight_windows`` undecoded windows).

Each demonstration Episode is published before its windows and carries, per
step, the index of the window whose feedback belongs to that step (the
window whose last sample is nearest to the step, within ``max_lag_s``; the
same rule as the offline cross-fitting in decoders/crossfit.py).

Simulated participant (``simulated_participant: true``): for the online
episodes the robot executes, label the actions against the scripted expert
(data/labels.py definitions), and after ``haemodynamic_delay_s`` (recording
time, divided by rate_factor) publish a recorded window of that label from
the chosen participant, naming the online episode and step it reacts to.
"""

from __future__ import annotations

import heapq
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rclpy.node import Node

from neuroloop_msgs.msg import Episode, FnirsWindow, NeuralFeedback
from neuroloop_nodes.configbase import ConfigError, ConfigSection
from neuroloop_nodes.nodes.common import declare_config, run_node
from neuroloop_nodes.nodes.convert import MessageError, episode_to_msg, f32, msg_to_episode
from neuroloop_nodes.nodes.qos import TOPIC_DEMONSTRATIONS, TOPIC_EPISODES, TOPIC_FEEDBACK, TOPIC_WINDOWS, TRAINING_DATA

TASK_CODE = {"RW": FnirsWindow.TASK_PASSIVE, "RP": FnirsWindow.TASK_ACTIVE}


@dataclass
class FnirsReplayNodeConfig(ConfigSection):
    source: str = "dataset"  # dataset | bag
    dataset_dir: str = ""  # source = dataset: a dataset directory in the fNIRS2RL layout
    bag: str = ""  # source = bag: a recorded bag directory (or .mcap file)
    interaction_task: str = "passive"  # which recordings: passive | active | pooled (loop-wide)
    participants: str = "all"  # "all" or comma-separated ids, e.g. "001,004"
    rate_factor: float = 1.0  # 1 = recorded pace, 100 = 100x faster, 0 = as fast as the decoder keeps up
    max_inflight_windows: int = 200  # rate_factor 0: windows published but not yet decoded
    window_stride: int = 1  # grid samples between window ends (1 = every 1/5.2 s)
    max_lag_s: float = 0.5  # a step takes the nearest window within this lag, else none
    publish_demonstrations: bool = True  # publish the replayed participants' demonstrations, aligned to windows
    wait_for_subscribers_s: float = 60.0  # wait this long for the nodes below to subscribe
    wait_for_nodes: str = "decoder,learner,sim"  # start streaming once these are up (comma-separated; "" = at once)
    simulated_participant: bool = False  # label the robot's online actions and send a recorded window of that label
    participant: str = ""  # whose recorded windows the simulated participant sends ("" = first replayed)
    granularity: str = "ternary"  # simulated participant: which label (binary | ternary | continuous) selects the window (loop-wide)
    participant_stride_steps: int = 10  # one window per this many executed steps (and the last step)
    haemodynamic_delay_s: float = 5.0  # recording-time delay from action to window end
    seed: int = 0  # seed of the simulated participant's window choice (loop-wide)

    def validate(self) -> None:
        if self.source not in ("dataset", "bag"):
            raise ConfigError(f"parameter 'source' must be dataset or bag, got {self.source!r}")
        if self.interaction_task not in ("passive", "active", "pooled"):
            raise ConfigError(f"parameter 'interaction_task' must be passive, active or pooled, got {self.interaction_task!r}")
        if self.granularity not in ("binary", "ternary", "continuous"):
            raise ConfigError(f"parameter 'granularity' must be binary, ternary or continuous, "
                              f"got {self.granularity!r}")
        for name in ("rate_factor", "max_lag_s", "haemodynamic_delay_s", "wait_for_subscribers_s"):
            if getattr(self, name) < 0:
                raise ConfigError(f"parameter '{name}' must be >= 0, got {getattr(self, name)}")
        for name in ("max_inflight_windows", "window_stride", "participant_stride_steps"):
            if getattr(self, name) < 1:
                raise ConfigError(f"parameter '{name}' must be >= 1, got {getattr(self, name)}")


def nearest_windows(step_times: np.ndarray, end_times: np.ndarray, max_lag_s: float) -> np.ndarray:
    """Per step, the index of the window whose end is nearest in time (within max_lag_s), else -1."""
    if len(end_times) == 0:
        return np.full(len(step_times), -1, np.int64)
    j = np.clip(np.searchsorted(end_times, step_times), 0, len(end_times) - 1)
    prev = np.clip(j - 1, 0, len(end_times) - 1)
    j = np.where(np.abs(end_times[prev] - step_times) <= np.abs(end_times[j] - step_times), prev, j)
    return np.where(np.abs(end_times[j] - step_times) <= max_lag_s, j, -1).astype(np.int64)


class FnirsReplayNode(Node):
    def __init__(self) -> None:
        super().__init__("fnirs_replay")
        self.config = c = declare_config(self, FnirsReplayNodeConfig)
        self.windows_pub = self.create_publisher(FnirsWindow, TOPIC_WINDOWS, TRAINING_DATA)
        self.demos_pub = self.create_publisher(Episode, TOPIC_DEMONSTRATIONS, TRAINING_DATA)
        self.create_subscription(NeuralFeedback, TOPIC_FEEDBACK, self.feedback_callback, TRAINING_DATA)
        self.rng = np.random.default_rng(c.seed)
        self.next_window_index = 0
        self.last_decoded = -1
        self.published_windows = 0
        self.events: list = []  # (recording time, order, kind, payload), replayed in time order
        self.pool = None
        if c.source == "dataset":
            self._load_dataset()
        else:
            self._load_bag()
        self.pending: list = []  # simulated participant: (due wall time, order, msg)
        if c.simulated_participant:
            if self.pool is None:
                raise ConfigError("parameter 'simulated_participant' needs source: dataset (recorded windows to draw from)")
            self.create_subscription(Episode, TOPIC_EPISODES, self.online_episode_callback, TRAINING_DATA)
        self.cursor = 0
        self.t0_wall = None
        self.t_wait = time.monotonic()
        self.create_timer(0.005, self.stream_callback)
        self.get_logger().info(f"ready: {len(self.events)} events to replay ({self._summary})"
                               + (", simulated participant on" if c.simulated_participant else ""))

    # -- sources -----------------------------------------------------------------------------------
    def _participants(self, available: list[str]) -> list[str]:
        if self.config.participants in ("", "all"):
            return available
        wanted = [p.strip().zfill(3) for p in self.config.participants.split(",") if p.strip()]
        missing = sorted(set(wanted) - set(available))
        if missing:
            raise ConfigError(f"parameter 'participants': {', '.join(missing)} not in the dataset "
                              f"(has {', '.join(available)})")
        return wanted

    def _load_dataset(self) -> None:
        from neuroloop_nodes.data.demonstrations import load_demonstrations
        from neuroloop_nodes.data.features import make_windows
        from neuroloop_nodes.data.loader import DataFormatError, load_dataset

        c = self.config
        if not c.dataset_dir:
            raise ConfigError("parameter 'dataset_dir' is empty (source: dataset); ./nl up generates a synthetic one")
        if not Path(c.dataset_dir).exists():
            raise ConfigError(f"parameter 'dataset_dir': {c.dataset_dir} does not exist")
        try:
            ds = load_dataset(c.dataset_dir, c.interaction_task)
        except (DataFormatError, FileNotFoundError, ValueError) as exc:
            raise ConfigError(f"parameter 'dataset_dir': {exc}") from None
        for what, why in ds.skipped:
            self.get_logger().warning(f"skipped {what}: {why}")
        pids = self._participants(sorted({s.participant for s in ds.sessions}))
        demos = load_demonstrations(ds.root, c.interaction_task, participants=pids) if c.publish_demonstrations else []
        self.demos = demos
        self.synthetic = ds.synthetic
        t_shift, n_demos = 0.0, 0
        pool_ws = []
        sessions = [s for s in ds.sessions if s.participant in pids]
        for s in sessions:
            ws = make_windows(s.times, s.values, stride=c.window_stride, sample_labels=s.sample_labels,
                              sample_episode=s.sample_episode, participant=s.participant, condition=s.condition,
                              session=s.key)
            if len(ws) == 0:
                self.get_logger().warning(f"{s.key}: no complete window, skipped")
                continue
            base = int(self.next_window_index)
            self.next_window_index += len(ws)
            start = ws.end_time[0]
            for i in range(len(ws)):
                self.events.append((t_shift + ws.end_time[i] - start, 1, "window", (s, ws, i, base + i)))
            pool_ws.append(ws)
            for ep in (e for e in demos if e.participant == s.participant and _cond(e) == s.condition):
                if s.clock_offset_s is None:
                    idx = np.full(ep.n_steps, -1, np.int64)
                else:
                    local = nearest_windows(ep.step_times + s.clock_offset_s, ws.end_time, c.max_lag_s)
                    idx = np.where(local >= 0, local + base, -1)
                first = ep.step_times[0] + (s.clock_offset_s or 0.0)
                self.events.append((t_shift + first - start - 1e-3, 0, "demo", (ep, idx)))
                n_demos += 1
            t_shift += ws.end_time[-1] - start + 1.0
        self.events.sort(key=lambda e: (e[0], e[1]))
        self.n_demos = n_demos
        self._demo_seq = 0
        self._summary = f"{len(sessions)} session(s) of {', '.join(pids)}, {self.next_window_index} windows, {n_demos} demonstrations"
        if c.simulated_participant:
            self._build_pool(pool_ws, demos)

    def _load_bag(self) -> None:
        from neuroloop_nodes.recording.bag import BagError, BagReader

        c = self.config
        try:
            reader = BagReader(c.bag)
        except BagError as exc:
            raise ConfigError(f"parameter 'bag': {exc}") from None
        wanted = {"/" + TOPIC_WINDOWS: "window_raw", "/" + TOPIC_DEMONSTRATIONS: "demo_raw"}
        self._check_bag_types(reader, wanted)
        t_first = None
        for m in reader.messages(topics=list(wanted)):  # streams, so a cut-off bag replays what it holds
            t = m.log_time_ns * 1e-9
            t_first = t if t_first is None else t_first
            self.events.append((t - t_first, 0, wanted[m.topic], m.data))
        if not reader.complete:
            self.get_logger().warning(f"{c.bag}: bag is incomplete (no summary); replaying what it holds")
        self.events.sort(key=lambda e: (e[0], e[1]))
        self.n_demos = sum(1 for e in self.events if e[2] == "demo_raw")
        self._summary = f"bag {c.bag}"

    def _check_bag_types(self, reader, topics) -> None:
        """Raw CDR replays only into the message definition it was recorded with."""
        from neuroloop_nodes.recording.msgdefs import MessageDefinitions

        defs = MessageDefinitions()
        for name in topics:
            t = reader.topics.get(name)
            if t is None or not t.type_description_hash:
                continue
            now = defs.type_hash(t.type)
            if now and now != t.type_description_hash:
                raise ConfigError(f"parameter 'bag': {name} was recorded as {t.type} {t.type_description_hash}, "
                                  f"the installed definition is {now}; its raw messages cannot be replayed "
                                  f"(record the bag again, or replay its dataset with source: dataset)")

    # -- streaming -------------------------------------------------------------------------------------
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
        return True

    def stream_callback(self) -> None:
        self._flush_participant()
        if self.cursor >= len(self.events):
            return
        c = self.config
        if self.t0_wall is None:
            if not self._matched() and time.monotonic() - self.t_wait < c.wait_for_subscribers_s:
                return
            if not self._matched():
                self.get_logger().warning("no decoder/learner matched; replaying anyway")
            self.t0_wall = time.monotonic()
        now = time.monotonic() - self.t0_wall
        budget = 500  # events per callback, so other callbacks get their turn
        while self.cursor < len(self.events) and budget:
            t, _, kind, payload = self.events[self.cursor]
            if c.rate_factor > 0 and t / c.rate_factor > now:
                break
            if c.rate_factor == 0 and kind.startswith("window") and \
                    self.published_windows - (self.last_decoded + 1) >= c.max_inflight_windows:
                break  # flow control: let the decoder catch up
            self._publish(kind, payload)
            self.cursor += 1
            budget -= 1
        if self.cursor >= len(self.events):
            self.get_logger().info(f"replay finished: {self.published_windows} windows, {self.n_demos} demonstrations")

    def _publish(self, kind: str, payload) -> None:
        if kind == "window":
            s, ws, i, index = payload
            self._publish_window(self._window_msg(ws, i, index, int(ws.episode[i]), -1, FnirsWindow.SOURCE_RECORDING,
                                                  s.participant, s.condition))
        elif kind == "demo":
            ep, idx = payload
            msg = episode_to_msg(ep, Episode, stamp=self.get_clock().now().to_msg())
            msg.window_indices = [int(v) for v in idx]
            msg.sequence_index, msg.sequence_length = self._demo_seq, self.n_demos
            self._demo_seq += 1
            self.demos_pub.publish(msg)
        elif kind == "window_raw":
            self.windows_pub.publish(payload)
            self.published_windows += 1
        elif kind == "demo_raw":
            self.demos_pub.publish(payload)

    def _publish_window(self, w: FnirsWindow) -> None:
        """Stamp on the loop clock as it goes out (the recording's time is in recording_stamp)."""
        w.header.stamp = self.get_clock().now().to_msg()
        self.windows_pub.publish(w)
        self.published_windows += 1

    def _window_msg(self, ws, i, index, episode_id, step_index, source, participant, condition) -> FnirsWindow:
        w = FnirsWindow()
        t = float(ws.end_time[i])
        sec = int(np.floor(t))
        w.recording_stamp.sec, w.recording_stamp.nanosec = sec, min(int(round((t - sec) * 1e9)), 999_999_999)
        w.header.frame_id = "fnirs"
        w.participant, w.interaction_task = participant, TASK_CODE.get(condition, 0)
        w.window_index, w.episode_id, w.step_index, w.source = int(index), int(episode_id), int(step_index), source
        w.channel_names = list(ws.spec.channels)
        w.n_samples = int(ws.samples.shape[1])
        w.samples = f32(ws.samples[i])
        w.sample_times = f32(-(np.arange(w.n_samples)[::-1]) / ws.spec.sample_rate_hz)
        w.features = f32(ws.features[i])
        w.feature_spec_id = ws.spec.spec_id
        labels = {k: float(v[i]) for k, v in ws.labels.items()}
        w.labels_known = all(np.isfinite(labels.get(k, np.nan)) for k in ("binary", "ternary", "continuous"))
        if w.labels_known:
            w.binary_label, w.ternary_label = int(labels["binary"]), int(labels["ternary"])
            w.continuous_label = float(labels["continuous"])
        w.synthetic = bool(getattr(self, "synthetic", False))
        return w

    def feedback_callback(self, msg: NeuralFeedback) -> None:
        self.last_decoded = max(self.last_decoded, int(msg.window_index))

    # -- simulated participant -----------------------------------------------------------------------
    def _build_pool(self, window_sets, demos) -> None:
        from neuroloop_nodes.data.features import WindowSet
        from neuroloop_nodes.data.labels import calibrate_threshold
        from neuroloop_nodes.sim.expert import action_deviations

        c = self.config
        ws = WindowSet.concat(window_sets)
        pid = c.participant.zfill(3) if c.participant else (ws.participant[0] if len(ws) else "")
        keep = (ws.participant == pid) & np.isfinite(ws.labels.get(c.granularity, np.full(len(ws), np.nan)))
        if not keep.any():
            raise ConfigError(f"parameter 'participant': no labelled windows of participant {pid!r} to draw from")
        self.pool = ws.subset(keep)
        self.pool_pid = pid
        devs = [action_deviations(e.actions, e.obs[:-1], e.desired_goal) for e in demos] or [np.zeros(1)]
        alld = np.concatenate(devs)
        self.dev_range = (float(alld.min()), float(max(alld.max(), alld.min() + 1e-9)))
        failed = [d.sum() for d, e in zip(devs, demos) if not e.successes[-1]]
        self.threshold = calibrate_threshold(np.asarray(failed))
        self.participant_counter = 0

    def online_episode_callback(self, msg: Episode) -> None:
        from neuroloop_nodes.data.labels import episode_labels
        from neuroloop_nodes.sim.expert import action_deviations

        c = self.config
        try:
            ep = msg_to_episode(msg)
        except MessageError as exc:
            self.get_logger().warning(f"simulated participant ignores a malformed episode: {exc}")
            return
        dev = action_deviations(ep.actions, ep.obs[:-1], ep.desired_goal)
        labels = episode_labels(dev, bool(ep.successes[-1]), self.threshold)
        lo, hi = self.dev_range
        labels["continuous"] = np.clip((dev - lo) / (hi - lo), 0.0, 1.0)
        steps = sorted(set(range(0, ep.n_steps, c.participant_stride_steps)) | {ep.n_steps - 1})
        pool_y = self.pool.labels[c.granularity]
        delay = c.haemodynamic_delay_s / c.rate_factor if c.rate_factor > 0 else 0.0
        due = time.monotonic() + delay
        for t in steps:
            y = labels[c.granularity][t]
            if c.granularity == "continuous":
                cand = np.argsort(np.abs(pool_y - y))[:20]
            else:
                cand = np.flatnonzero(pool_y == y)
                if cand.size == 0:  # this participant never produced that label: nearest label instead
                    cand = np.flatnonzero(np.abs(pool_y - y) == np.abs(pool_y - y).min())
            i = int(self.rng.choice(cand))
            w = self._window_msg(self.pool, i, self.next_window_index, ep.episode_id, t, FnirsWindow.SOURCE_PARTICIPANT,
                                 self.pool_pid, str(self.pool.condition[i]))
            # ground truth = the label of the action it reacts to, not of the recorded window's own context
            w.labels_known = True
            w.binary_label, w.ternary_label = int(labels["binary"][t]), int(labels["ternary"][t])
            w.continuous_label = float(labels["continuous"][t])
            self.next_window_index += 1
            self.participant_counter += 1
            heapq.heappush(self.pending, (due, self.participant_counter, w))

    def _flush_participant(self) -> None:
        now = time.monotonic()
        while self.pending and self.pending[0][0] <= now:
            _, _, w = heapq.heappop(self.pending)
            self._publish_window(w)


def _cond(ep) -> str:
    return "RW" if (ep.episode_id // 10000) % 10 == 0 else "RP"


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(FnirsReplayNode, args))


if __name__ == "__main__":
    main()
