"""The closed loop in one process: the trainer's robot, a simulated participant, a decoder and the
learner's feedback matcher, without DDS.

Why: measuring online feedback takes several seeds per arm, each to 0.9 eval success, and the graph
(`./nl up`) spends both cores of this machine on one run; here a run is one single-threaded process,
so two run side by side. The parts are the graph's own: the causal (or recorded) simulated
participant (sources/participant.py), a per-participant decoder bundle (decoders/per_participant.py,
as the decoder node routes windows), the FeedbackMatcher (loop/matcher.py, the learner node's rule)
and the learner's online label controls (agent/augmentation.py ``OnlineControls``). What differs is
time: an online episode goes to the learner once the participant has watched the next one (the
windows about its last seconds come then; ``online_wait_s`` is one episode), where the graph waits
``online_feedback_wait_s`` of wall time. Runs here do not resume from a checkpoint (the participant's
state is not saved).

    ./nl learn train --feedback decoded --dataset data/synthetic_v3 --decoder ARTIFACT \\
        --out runs/live/decoded-s1 --set seed=1

(the trainer's one front door, ``loop/train_cli.py``; this module has no command line of its own).
``--feedback``: off (episodes without feedback), decoded, shuffled, constant, oracle, or the
mean-matched controls shuffled_online, constant_matched and episode_mean (the label control on online
feedback only: the demonstrations keep ``augmentation.labels``; agent/augmentation.py defines them).
``--set augmentation.online_centring=online`` centres by the online steps' own mean (no mean left). Centred
(``augmentation.online_centre``), constant feedback adds exactly 0: the online episodes then reach the
learner as late as with feedback, with no bonus, which isolates that delay.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from neuroloop_nodes.configbase import ConfigError, ConfigSection, add_config_options, check_choice, check_range
from neuroloop_nodes.decoders.protocol import RoutingDecoder, StreamDecoder
from neuroloop_nodes.decoders.registry import load_artifact
from neuroloop_nodes.loop.matcher import ONLINE_CREDIT, FeedbackMatcher
from neuroloop_nodes.defaults import (CREDIT_RULE, HAEMODYNAMIC_DELAY_S, PARTICIPANT, PARTICIPANT_DRIVE,
                                      PARTICIPANT_STRIDE_STEPS, RESPONSE_SPREAD_STEPS, WINDOW_STRIDE_SAMPLES)
from neuroloop_nodes.types import PARTICIPANT_DRIVES, DecodeResult, Granularity

__all__ = ["InProcessFeedback", "ClosedLoopConfig", "closed_loop_feedback", "add_closed_loop_options", "run", "ARMS"]

ARMS = ("off", "decoded", "shuffled", "constant", "oracle", "shuffled_online", "constant_matched", "episode_mean")
TRUTH_SOURCE = 1  # FnirsWindow.SOURCE_PARTICIPANT


@dataclass
class ClosedLoopConfig(ConfigSection):
    """Who watches the robot and how their windows credit its steps (the command line's options; a
    sweep's ``closed_loop`` section)."""

    participant: str = PARTICIPANT  # the dataset's participant who watches the robot (a number such as 005)
    participant_model: str = "causal"  # causal (generator v3) or recorded (windows drawn by label)
    stride_steps: int = PARTICIPANT_STRIDE_STEPS  # one window per this many steps of an online episode
    delay_s: float = HAEMODYNAMIC_DELAY_S  # haemodynamic delay: a window reacts to the step this long before its end
    # how a window's verdict credits steps (loop/matcher.py): response (the steps near the one it reacts
    # to) or forward_fill (every step until the next window)
    credit: str = CREDIT_RULE
    spread_steps: int = RESPONSE_SPREAD_STEPS  # credit response: steps on either side of that step that share its verdict
    # the causal participant reacts to the action error and the events (both), or to one alone
    participant_drive: str = PARTICIPANT_DRIVE

    def validate(self) -> None:
        check_choice("closed_loop.participant_model", self.participant_model, ("causal", "recorded"))
        check_choice("closed_loop.participant_drive", self.participant_drive, PARTICIPANT_DRIVES)
        if self.participant_drive != "both" and self.participant_model != "causal":
            raise ConfigError(f"closed_loop.participant_drive is {self.participant_drive!r}: only participant_model "
                              "causal has a drive")
        check_choice("closed_loop.credit", self.credit, ONLINE_CREDIT)
        check_range("closed_loop.stride_steps", self.stride_steps, 1, 1000)
        check_range("closed_loop.spread_steps", self.spread_steps, 0, 1000)
        check_range("closed_loop.delay_s", self.delay_s, 0.0, 60.0)
        if not str(self.participant).strip().isdigit():
            raise ConfigError(f"closed_loop.participant: a participant number such as '005', got {self.participant!r}")


class InProcessFeedback:
    """``take(episode)`` -> the online episodes now ready, with their feedback (see the module docstring)."""

    def __init__(self, participant, decoder, granularity: str, credit: str = CREDIT_RULE,
                 spread_steps: int = RESPONSE_SPREAD_STEPS):
        self.participant, self.decoder, self.granularity = participant, decoder, granularity
        self.matcher = FeedbackMatcher(granularity, online_wait_s=1.0, online_feedback=True, online_credit=credit,
                                       response_spread_steps=spread_steps)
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
            raise SystemExit(f"error: --participant-model causal needs a generator-v3 dataset; {marker} does not exist")
        t0 = clock_after_recording(recorded_windows.end_time if recorded_windows is not None else [])
        return CausalParticipant(json.loads(marker.read_text()), demos, participant, stride_steps, seed, spec,
                                 delay_s, where=str(marker), t0=t0, drive=drive)
    return SimulatedParticipant([recorded_windows], demos, granularity, participant, stride_steps, seed, True)


def check_schedule(cfg) -> None:
    if cfg.schedule.overlap:
        raise ConfigError("parameter 'schedule.overlap' is true: the closed loop hands over episodes one at a time "
                          "(set schedule.overlap=false)")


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
                          f"({meta} field 'delay_s'), but closed_loop.delay_s is {float(delay_s):g}: set "
                          f"closed_loop.delay_s to {float(fitted):g}")


def closed_loop_feedback(cfg, dataset: str, decoder: str, loop: ClosedLoopConfig) -> InProcessFeedback:
    """The trainer's ``online`` source for a run of ``cfg`` (LearnerConfig): ``loop.participant`` of
    ``dataset`` watching the robot, their windows decoded by the artifact ``decoder``."""
    # lazy: these load pandas and scikit-learn; importing this module does not
    from neuroloop_nodes.data.demonstrations import load_demonstrations as load_recorded
    from neuroloop_nodes.data.loader import load_dataset
    from neuroloop_nodes.decoders.evaluation import dataset_windows

    check_schedule(cfg)
    check_decoder_delay(decoder, loop.delay_s)
    ws = dataset_windows(load_dataset(dataset, cfg.demos.task), stride=WINDOW_STRIDE_SAMPLES)
    mine = ws.subset(ws.participant == str(loop.participant).zfill(3))
    demos = load_recorded(dataset, cfg.demos.task)
    participant = build_participant(dataset, demos, loop.participant_model, loop.participant, loop.stride_steps,
                                    cfg.seed, cfg.demos.granularity, loop.delay_s, ws.spec, mine,
                                    loop.participant_drive)
    return InProcessFeedback(participant, load_artifact(decoder), cfg.demos.granularity, loop.credit,
                             loop.spread_steps)


def run(cfg, out: str | Path, dataset: str, decoder: str, loop: ClosedLoopConfig, feedback: str = "decoded",
        progress: bool = True) -> int:
    """Train ``cfg`` with the closed loop's feedback in this process (``learn train --feedback`` and this
    module's command line); writes OUT/closed_loop.json. 0 done, 130 interrupted."""
    # lazy: loop.trainer loads torch; importing this module does not
    from neuroloop_nodes.loop.trainer import Trainer

    if feedback not in ARMS:
        raise ConfigError(f"--feedback must be one of {list(ARMS)}, got {feedback!r}")
    if feedback != "off":
        check_schedule(cfg)  # before the trainer starts anything
    trainer = Trainer(cfg, out, progress=progress, tensorboard=False)
    if feedback != "off":
        trainer.online = closed_loop_feedback(cfg, dataset, decoder, loop)
    status = trainer.run()
    summary = {"status": status, "online_feedback": feedback, "env_steps": trainer.learner.env_steps,
               **(trainer.online.summary() if trainer.online is not None else {})}
    (Path(out) / "closed_loop.json").write_text(json.dumps(summary, indent=1, sort_keys=True))
    print(json.dumps(summary))
    return 0 if status == "done" else 130  # as learn train: interrupted (Ctrl-C), the run's files are complete


def add_closed_loop_options(ap: argparse.ArgumentParser, required: bool = True) -> None:
    """--dataset, --decoder and one option per ClosedLoopConfig field (generated from the config)."""
    g = ap.add_argument_group("closed loop", "the simulated participant, its decoder and the credit rule")
    g.add_argument("--dataset", required=required, help="the dataset the demonstrations and the participant come from")
    g.add_argument("--decoder", required=required, help="decoder artifact for the participant's windows")
    add_config_options(ap, ClosedLoopConfig, "closed loop: participant and credit")
