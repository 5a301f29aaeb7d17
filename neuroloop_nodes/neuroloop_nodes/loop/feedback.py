"""Online feedback in one process: the feedback source the trainer's loop takes its online episodes
from when ``feedback.mode`` is not off, built from the run's participant (``ClosedLoopConfig``).

Why: measuring online feedback takes several seeds per arm, each to 0.9 eval success, and the graph
(`./nl up`) spends both cores of this machine on one run; here a run is one single-threaded process,
so two run side by side. The parts are the graph's own: the causal (or recorded) simulated
participant (sources/participant.py), a per-participant decoder bundle (decoders/per_participant.py,
as the decoder node routes windows), the FeedbackMatcher (loop/matcher.py, the learner node's rule)
and the learner's online label controls (agent/augmentation.py ``OnlineControls``). What differs is
time: an online episode goes to the learner once the participant has watched the next one (the
windows about its last seconds come then), where the graph waits ``feedback.wait_s`` of wall time.
Runs here do not resume from a checkpoint (the participant's state is not saved).

    ./nl learn train --feedback decoded --dataset data/synthetic_v3 --decoder ARTIFACT \\
        --out runs/live/decoded-s1 --set seed=1

``--feedback MODE`` is ``--set feedback.mode=MODE`` (agent/signal_config.py ``FeedbackConfig``): off (episodes
without feedback), decoded, shuffled, constant, oracle, or the mean-matched controls shuffled_online,
constant_matched and episode_mean (the label control on online feedback only: the demonstrations keep
``augmentation.labels``; agent/augmentation.py defines them); ``--set feedback.credit=forward_fill``
changes how a window credits steps. ``--set augmentation.online_centring=online`` centres by the online
steps' own mean (no mean left). Centred (``augmentation.online_centre``), constant feedback adds exactly
0: the online episodes then reach the learner as late as with feedback, with no bonus, which isolates
that delay.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from neuroloop_nodes.agent.config import FeedbackConfig
from neuroloop_nodes.configbase import ConfigError, ConfigSection, check_choice, check_range
from neuroloop_nodes.decoders.protocol import RoutingDecoder, StreamDecoder
from neuroloop_nodes.decoders.registry import load_artifact
from neuroloop_nodes.loop.matcher import WATCHED, FeedbackMatcher
from neuroloop_nodes.defaults import (HAEMODYNAMIC_DELAY_S, PARTICIPANT, PARTICIPANT_DRIVE, PARTICIPANT_STRIDE_STEPS,
                                      WINDOW_STRIDE_SAMPLES)
from neuroloop_nodes.types import PARTICIPANT_DRIVES, DecodeResult, Granularity

__all__ = ["InProcessFeedback", "ClosedLoopConfig", "closed_loop_feedback"]

TRUTH_SOURCE = 1  # FnirsWindow.SOURCE_PARTICIPANT


@dataclass
class ClosedLoopConfig(ConfigSection):
    """Who watches the robot in one process and the decoder of their windows (``learn train``'s options
    with ``--feedback``; a sweep's ``closed_loop`` section). How a verdict credits steps is the
    ``feedback`` section's."""

    dataset: str = ""  # the dataset the demonstrations and the participant come from (a generator-v3 one for causal)
    decoder: str = ""  # decoder artifact for the participant's windows
    participant: str = PARTICIPANT  # the dataset's participant who watches the robot (a number such as 005)
    participant_model: str = "causal"  # causal (generator v3) or recorded (windows drawn by label)
    # the names the replay node's participant has (nodes/replay_params.py), so the graph and this loop say it alike
    participant_stride_steps: int = PARTICIPANT_STRIDE_STEPS  # one window per this many steps of an online episode
    haemodynamic_delay_s: float = HAEMODYNAMIC_DELAY_S  # a window reacts to the step this long before its end
    # the causal participant reacts to the action error and the events (both), or to one alone
    participant_drive: str = PARTICIPANT_DRIVE

    # a sweep section written before the replay's names were adopted is read in them
    RENAMED = {"stride_steps": "participant_stride_steps", "delay_s": "haemodynamic_delay_s"}

    def check_sources(self, mode: str) -> None:
        """A run with feedback needs both files; say which are missing before anything is made."""
        missing = [f"--{k}" for k in ("dataset", "decoder") if not getattr(self, k)]
        if missing:
            raise ConfigError(f"feedback.mode {mode} needs {' and '.join(missing)} (closed_loop.dataset, "
                              "closed_loop.decoder: the participant's dataset and the decoder of their windows)")

    def validate(self) -> None:
        check_choice("closed_loop.participant_model", self.participant_model, ("causal", "recorded"))
        check_choice("closed_loop.participant_drive", self.participant_drive, PARTICIPANT_DRIVES)
        if self.participant_drive != "both" and self.participant_model != "causal":
            raise ConfigError(f"closed_loop.participant_drive is {self.participant_drive!r}: only participant_model "
                              "causal has a drive")
        check_range("closed_loop.participant_stride_steps", self.participant_stride_steps, 1, 1000)
        check_range("closed_loop.haemodynamic_delay_s", self.haemodynamic_delay_s, 0.0, 60.0)
        if not str(self.participant).strip().isdigit():
            raise ConfigError(f"closed_loop.participant: a participant number such as '005', got {self.participant!r}")


class InProcessFeedback:
    """``take(episode)`` -> the online episodes now ready, with their feedback (see the module docstring)."""

    def __init__(self, participant, decoder, granularity: str, rules: FeedbackConfig = WATCHED):
        if not rules.on:
            raise ConfigError("an online feedback source needs feedback.mode not off")
        self.participant, self.decoder, self.granularity = participant, decoder, granularity
        # wait_s is the graph's wall time: here an episode waits for the next one (take's clock)
        self.matcher = FeedbackMatcher(granularity, rules=rules, online_wait_s=1.0)
        self.clock, self.next_index, self.windows = 0.0, 0, 0

    def _decode(self, ws):
        x = np.stack([w.features for w in ws])
        if isinstance(self.decoder, StreamDecoder):  # with the windows of the episode before each
            return self.decoder.decode_stream(x, [w.participant for w in ws], [w.episode_id for w in ws])
        if isinstance(self.decoder, RoutingDecoder):
            return self.decoder.decode_windows(x, [w.participant for w in ws],
                                               [f"{w.participant}_{w.condition}" for w in ws],
                                               [w.recording_time - w.spec.window_seconds for w in ws])
        return self.decoder.decode_batch(x)

    def take(self, episode):
        ws = self.participant.react(episode, self.next_index)
        self.next_index += len(ws)
        self.windows += len(ws)
        if ws:
            classes, conf, _, err = self._decode(ws)
            for w, c, p, e in zip(ws, classes, conf, err):
                self.matcher.add_window(w.index, self.clock, w.episode_id, w.step_index,
                                        (TRUTH_SOURCE, w.labels[self.granularity]))
                self.matcher.add_feedback(w.index, DecodeResult(int(c), float(p), float(e)))
        self.matcher.add_online(episode, self.clock)
        self.clock += 1.0
        return self.matcher.ready_online(self.clock - 0.5)

    def summary(self) -> dict:
        # scikit-learn only when a model is fitted or evaluated
        from sklearn.metrics import balanced_accuracy_score

        pairs = self.matcher.decoded_with_truth()
        out = {"windows": self.windows, **self.matcher.counts}
        if pairs and self.granularity != Granularity.CONTINUOUS:
            y = [int(t) for _, t, _ in pairs]
            yhat = [int(d[0]) for _, _, d in pairs]
            out["window_balanced_accuracy"] = float(balanced_accuracy_score(y, yhat))
        elif len(pairs) > 2:  # continuous: how well the decoded error follows the named step's true error
            y = np.array([float(t) for _, t, _ in pairs])
            yhat = np.array([float(d[2]) for _, _, d in pairs])
            ok = np.isfinite(y) & np.isfinite(yhat)
            if ok.sum() > 2 and y[ok].std() > 0 and yhat[ok].std() > 0:
                out["window_error_r"] = float(np.corrcoef(y[ok], yhat[ok])[0, 1])
        return out


def build_participant(dataset: str, demos, model: str, participant: str, stride_steps: int, seed: int,
                      granularity: str, delay_s: float, spec, recorded_windows=None, drive: str = PARTICIPANT_DRIVE):
    # lazy: data.loader loads pandas; importing this module does not
    from neuroloop_nodes.data.loader import SYNTHETIC_MARKER
    # lazy: sources.participant loads pandas; importing this module does not
    from neuroloop_nodes.sources.participant import CausalParticipant, SimulatedParticipant, clock_after_recording

    if model == "causal":
        marker = Path(dataset) / SYNTHETIC_MARKER
        if not marker.is_file():
            raise ConfigError(f"closed_loop.participant_model causal needs a generator-v3 dataset; {marker} does not exist")
        t0 = clock_after_recording(recorded_windows.end_time if recorded_windows is not None else [])
        return CausalParticipant(json.loads(marker.read_text()), demos, participant, stride_steps, seed, spec,
                                 delay_s, where=str(marker), t0=t0, drive=drive)
    return SimulatedParticipant([recorded_windows], demos, granularity, participant, stride_steps, seed, True)


def check_decoder_delay(decoder: str, delay_s: float) -> None:
    """A decoder fitted with windows attributed at one delay (its artifact's ``delay_s``, sources/
    calibration.py) decodes the error of the step that far back: crediting it at another delay would
    pair each estimate with the wrong step."""
    meta = Path(str(decoder)).with_suffix(".json")
    try:
        fitted = json.loads(meta.read_text()).get("delay_s")
    except (OSError, ValueError):
        return  # the artifact's loader says what is wrong with it
    if fitted is not None and abs(float(fitted) - float(delay_s)) > 1e-9:
        raise ConfigError(f"decoder {decoder}: fitted with windows attributed {float(fitted):g} s before their end "
                          f"({meta} field 'delay_s'), but closed_loop.haemodynamic_delay_s is {float(delay_s):g}: "
                          f"set closed_loop.haemodynamic_delay_s to {float(fitted):g}")


def closed_loop_feedback(cfg, loop: ClosedLoopConfig) -> InProcessFeedback:
    """The trainer's online feedback source for a run of ``cfg`` (LearnerConfig, ``feedback`` on):
    ``loop.participant`` of ``loop.dataset`` watching the robot, their windows decoded by the artifact
    ``loop.decoder``, credited by ``cfg.feedback``."""
    # lazy: these load pandas and scikit-learn; importing this module does not
    from neuroloop_nodes.data.demonstrations import load_demonstrations as load_recorded
    from neuroloop_nodes.data.loader import load_dataset
    from neuroloop_nodes.decoders.evaluation import dataset_windows

    loop.check_sources(cfg.feedback.mode)
    check_decoder_delay(loop.decoder, loop.haemodynamic_delay_s)
    ws = dataset_windows(load_dataset(loop.dataset, cfg.demos.task), stride=WINDOW_STRIDE_SAMPLES)
    mine = ws.subset(ws.participant == str(loop.participant).zfill(3))
    demos = load_recorded(loop.dataset, cfg.demos.task)
    participant = build_participant(loop.dataset, demos, loop.participant_model, loop.participant,
                                    loop.participant_stride_steps, cfg.seed, cfg.demos.granularity,
                                    loop.haemodynamic_delay_s, ws.spec, mine,
                                    loop.participant_drive)
    return InProcessFeedback(participant, load_artifact(loop.decoder), cfg.demos.granularity, cfg.feedback)
