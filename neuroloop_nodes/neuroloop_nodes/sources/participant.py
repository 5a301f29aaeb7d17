"""The simulated participant: reacts to the robot's online actions with a recorded window of their label.

For each online episode, label its actions against the scripted expert (data/labels.py
definitions: whole-action deviation, outcome, a ternary threshold calibrated on the replayed
demonstrations, continuous deviation min-max scaled by the demonstrations' range); for every
``stride_steps``-th step (and the last) draw, seeded, a recorded window of the chosen
participant that carries that step's label (continuous: one of the 20 nearest; a label the
participant never produced: the nearest label). The window names the episode and step it
reacts to, and carries the action's label as its ground truth. The node sends it after the
haemodynamic delay.

``CausalParticipant`` (``model: causal``) is the participant of generator v3 instead: it watches
each online episode at the recorded pace (the dataset's step period, a 1-2.5 s pause after
each episode), and its modelled fNIRS (data/causal.py, with the participant's own physiology
from the dataset's marker file) is driven only by what it has seen so far: each step's action
error and the grasp, lift, drop, success and failure events. The stream is cut into windows by
the live windower; a window ending at time e reacts to the last step seen at or before
e - delay and carries that step's labels as ground truth. Windows about an episode's last
seconds come with the next episode, when the participant's clock has passed them.
"""

from __future__ import annotations

import heapq
import json
from pathlib import Path

import numpy as np

from neuroloop_nodes.configbase import ConfigError
from neuroloop_nodes.data.features import DEFAULT_SPEC, WindowSet
from neuroloop_nodes.data.labels import calibrate_threshold, episode_labels
from neuroloop_nodes.data.loader import SYNTHETIC_MARKER
from neuroloop_nodes.sim.expert import action_deviations
from neuroloop_nodes.sources.base import WindowOut, from_window_set
from neuroloop_nodes.sources.windower import OnlineWindower
from neuroloop_nodes.defaults import HAEMODYNAMIC_DELAY_S, PARTICIPANT_DRIVE, PARTICIPANT_STRIDE_STEPS
from neuroloop_nodes.types import GRANULARITIES, PARTICIPANT_DRIVES, Episode, Granularity


class ActionLabeller:
    """The data/labels.py labels of an online episode's actions, calibrated on the demonstrations."""

    def __init__(self, demos: list[Episode]):
        devs = [action_deviations(e.actions, e.obs[:-1], e.desired_goal) for e in demos] or [np.zeros(1)]
        alld = np.concatenate(devs)
        self.dev_range = (float(alld.min()), float(max(alld.max(), alld.min() + 1e-9)))
        failed = [d.sum() for d, e in zip(devs, demos) if not e.successes[-1]]
        self.threshold = calibrate_threshold(np.asarray(failed))

    def labels(self, ep: Episode) -> dict[str, np.ndarray]:
        """Per-step labels (binary, ternary, continuous), and "deviation": the raw action error."""

        dev = action_deviations(ep.actions, ep.obs[:-1], ep.desired_goal)
        labels = episode_labels(dev, bool(ep.successes[-1]), self.threshold)
        lo, hi = self.dev_range
        labels["continuous"] = np.clip((dev - lo) / (hi - lo), 0.0, 1.0)
        labels["deviation"] = dev
        return labels


class SimulatedParticipant:
    def __init__(self, window_sets: list, demos: list[Episode], granularity: str, participant: str = "",
                 stride_steps: int = PARTICIPANT_STRIDE_STEPS, seed: int = 0, synthetic: bool = False):
        ws = WindowSet.concat(window_sets)
        pid = participant.zfill(3) if participant else (str(ws.participant[0]) if len(ws) else "")
        keep = (ws.participant == pid) & np.isfinite(ws.labels.get(granularity, np.full(len(ws), np.nan)))
        if not keep.any():
            raise ConfigError(f"parameter 'participant': no labelled windows of participant {pid!r} to draw from")
        self.pool, self.pid, self.granularity = ws.subset(keep), pid, granularity
        self.stride_steps, self.synthetic = stride_steps, synthetic
        self.rng = np.random.default_rng(seed)
        self.labeller = ActionLabeller(demos)
        self.dev_range, self.threshold = self.labeller.dev_range, self.labeller.threshold

    def labels(self, ep: Episode) -> dict[str, np.ndarray]:
        """Per-step labels of an online episode's actions (binary, ternary, continuous)."""
        return self.labeller.labels(ep)

    def react(self, ep: Episode, first_index: int) -> list[WindowOut]:
        """The windows this participant sends about ``ep``, indexed from ``first_index``."""
        labels = self.labels(ep)
        steps = sorted(set(range(0, ep.n_steps, self.stride_steps)) | {ep.n_steps - 1})
        pool_y = self.pool.labels[self.granularity]
        out = []
        for t in steps:
            y = labels[self.granularity][t]
            if self.granularity == Granularity.CONTINUOUS:
                cand = np.argsort(np.abs(pool_y - y))[:20]
            else:
                cand = np.flatnonzero(pool_y == y)
                if cand.size == 0:  # this participant never produced that label: nearest label instead
                    cand = np.flatnonzero(np.abs(pool_y - y) == np.abs(pool_y - y).min())
            i = int(self.rng.choice(cand))
            w = from_window_set(self.pool, i, first_index + len(out), "participant", episode_id=ep.episode_id,
                                step_index=t, participant=self.pid, synthetic=self.synthetic)
            # ground truth = the label of the action it reacts to, not of the recorded window's own context
            w.labels = {k: float(labels[k][t]) for k in GRANULARITIES}
            out.append(w)
        return out


def clock_after_recording(end_times) -> float:
    """Where a causal participant's clock starts: a minute after its recorded session's last window
    (0 without one), so a per-participant decoder routes its windows to the calibrated model, not
    the early one (decoders/per_participant.py)."""
    e = np.asarray(end_times, dtype=np.float64)
    return float(e.max()) + 60.0 if e.size else 0.0


class CausalParticipant:
    """Generator v3's participant watching the robot online (module docstring)."""

    def __init__(self, marker: dict, demos: list[Episode], participant: str,
                 stride_steps: int = PARTICIPANT_STRIDE_STEPS, seed: int = 0, spec=None,
                 delay_s: float = HAEMODYNAMIC_DELAY_S, condition: str = "RW", where: str = "the dataset's marker file",
                 t0: float = 0.0, drive: str = PARTICIPANT_DRIVE):
        # lazy: data.causal loads scipy; importing this module does not
        from neuroloop_nodes.data.causal import BurstClock, CausalSignal, DriveModel, Physiology

        if marker.get("generator") != 3 or "physiology" not in marker:
            raise ConfigError(f"parameter 'participant_model' is causal but {where} is not of generator v3 (no "
                              "'physiology'): generate one with `./nl decoders generate DIR --preset v3`")
        pid = participant.zfill(3) if participant else ""
        key = f"{pid}_{condition}"
        if key not in marker["physiology"]:
            raise ConfigError(f"parameter 'participant': {where} has no participant {key!r}; it has "
                              f"{sorted(marker['physiology'])}")
        cfg = marker.get("config", {})
        self.pid, self.condition, self.delay_s = pid, condition, float(delay_s)
        self.step_period = float(cfg.get("step_period_s", 0.106))
        rate = float(cfg.get("sample_rate_hz", 5.2))
        dm = marker["drive_model"]
        if drive not in PARTICIPANT_DRIVES:
            raise ConfigError(f"parameter 'participant_drive' must be one of {list(PARTICIPANT_DRIVES)}, got {drive!r}")
        # what the participant's brain reacts to: the generator's drive, or one part of it alone (the other
        # weights 0), to tell whether decoded feedback helps through action quality or through events
        self.drive = drive
        self.model = DriveModel(error_weight=0.0 if drive == "events" else float(dm["error_weight"]),
                                error_scale=float(dm["error_scale"][condition]),
                                event_weights={k: 0.0 if drive == "action" else float(v)
                                               for k, v in dm["event_weights"].items()})
        self.model.validate()
        self.rng = np.random.default_rng([seed, 24])
        self.signal = CausalSignal(Physiology.from_dict(marker["physiology"][key]), self.rng,
                                   float(cfg.get("label_strength", 1.8)), float(marker["response_scale"][condition]))
        self.spec = spec or DEFAULT_SPEC
        # t0: where the participant's clock starts (clock_after_recording)
        self.bursts = BurstClock(t0, self.rng, rate)
        self.windower = OnlineWindower(self.spec, hop=max(1, round(stride_steps * self.step_period * rate)))
        self.clock = t0 + 6.0  # the first step a few seconds into the recording, as in the generator
        self.labeller = ActionLabeller(demos)
        self.seen: list[tuple[float, int, int, dict]] = []  # (time, episode, step, labels) of recent steps
        self.synthetic = True

    def labels(self, ep: Episode) -> dict[str, np.ndarray]:
        return self.labeller.labels(ep)

    def react(self, ep: Episode, first_index: int) -> list[WindowOut]:
        """Watch ``ep``; the windows whose end the participant's clock has now passed."""
        # lazy: data.causal loads scipy; importing this module does not
        from neuroloop_nodes.data.causal import step_drive, step_events

        labels = self.labels(ep)
        dts = self.step_period * (1 + 0.05 * self.rng.standard_normal(ep.n_steps)).clip(0.5, 2.0)
        times = self.clock + np.cumsum(dts)
        drive = step_drive(labels["deviation"], step_events(ep.obs, ep.successes), self.model)
        horizon = float(times[-1] + self.rng.uniform(1.0, 2.5))  # the pause before the next episode
        self.signal.see(times, drive, horizon=horizon)
        self.seen = [s for s in self.seen if s[0] > times[0] - 60.0]
        self.seen += [(float(t), int(ep.episode_id), k, {g: float(labels[g][k]) for g in GRANULARITIES})
                      for k, t in enumerate(times)]
        self.clock = horizon
        st = self.bursts.until(horizon)
        return self._windows(self.windower.push(st, self.signal.render(st)), first_index)

    def _windows(self, live, first_index: int) -> list[WindowOut]:
        out = []
        t_seen = np.array([s[0] for s in self.seen])
        for w in live:
            i = int(np.searchsorted(t_seen, w.end_time - self.delay_s, side="right")) - 1
            if i < 0 or w.end_time - self.delay_s - t_seen[i] > 3.0:  # before the first step, or a long rest
                continue
            _, episode, step, lab = self.seen[i]
            out.append(WindowOut(index=first_index + len(out), recording_time=float(w.end_time), samples=w.samples,
                                 features=w.features, spec=self.spec, kind="participant", participant=self.pid,
                                 condition=self.condition, episode_id=episode, step_index=step, labels=dict(lab),
                                 synthetic=True))
        return out


def causal_participant_from_dataset(dataset_dir: str, demos: list[Episode], window_sets: list, participant: str,
                                    stride_steps: int, seed: int, delay_s: float, interaction_task: str,
                                    drive: str = PARTICIPANT_DRIVE):
    """The replay node's CausalParticipant: generator v3's marker file of ``dataset_dir``, the clock after
    this participant's recorded windows (``window_sets``)."""

    marker_path = Path(dataset_dir) / SYNTHETIC_MARKER
    if not marker_path.is_file():
        raise ConfigError(f"parameter 'participant_model' is causal but {marker_path} does not exist: the causal "
                          "participant needs a generator-v3 dataset (`./nl decoders generate DIR --preset v3`)")
    ws = WindowSet.concat(window_sets) if window_sets else None
    pid = (participant or "001").zfill(3)
    mine = ws.end_time[ws.participant == pid] if ws is not None else np.zeros(0)
    return CausalParticipant(json.loads(marker_path.read_text()), demos, pid, stride_steps, seed,
                             ws.spec if ws is not None else None, delay_s,
                             "RP" if interaction_task == "active" else "RW", where=str(marker_path),
                             t0=clock_after_recording(mine), drive=drive)


def participant_for(c, schedule):
    """The replay node's simulated participant (``c``: FnirsReplayNodeConfig with
    ``feedback.mode`` not off; ``schedule``: its recorded source's), causal or recorded."""
    if c.participant_model == "causal":
        return causal_participant_from_dataset(c.dataset_dir, schedule.demos, schedule.window_sets, c.participant,
                                               c.participant_stride_steps, c.seed, c.haemodynamic_delay_s,
                                               c.interaction_task, c.participant_drive)
    return SimulatedParticipant(schedule.window_sets, schedule.demos, c.granularity, c.participant,
                                c.participant_stride_steps, c.seed, schedule.synthetic)


class DelayedWindows:
    """The participant's windows about each online episode, held until they are due (the haemodynamic
    delay on the loop's clock), then handed out in due order."""

    def __init__(self, participant) -> None:
        self.participant, self.pending = participant, []  # heap of (due time, window index, window)

    def react(self, episode: Episode, first_index: int, due: float) -> int:
        """Queue the windows about ``episode`` (numbered from ``first_index``); returns how many."""

        windows = self.participant.react(episode, first_index)
        for w in windows:
            heapq.heappush(self.pending, (due, w.index, w))
        return len(windows)

    def due(self, now: float) -> list:
        out = []
        while self.pending and self.pending[0][0] <= now:
            out.append(heapq.heappop(self.pending)[2])
        return out
