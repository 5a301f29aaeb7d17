"""A decoder fitted on calibration sessions: each participant watching scripted robot episodes whose
action error is known, every window labelled with the step ``haemodynamic_delay_s`` before its end.

    ./nl decoders calibrate DATASET --out ARTIFACT [--haemodynamic-delay-s 5] [--episodes 200] [--granularity continuous] [--lags 3]

Why (issue 41, benchmarks/bench_online_decoding.py): the bundle fitted on the recorded passive
sessions sees the demonstrations' forced errors and label convention, and a window ending 5 s after
a step holds only the rising edge of the response to it. A calibration block of the kind the loop
will show (the robot making errors of every size) at a delay nearer the response's peak decodes the
online windows better: pooled online window r 0.376 (bundle, 5 s) against 0.436-0.469 (this, 5-8 s)
on five participants, the same held-out sessions (docs/results/decoders/online.csv). Here the
participant is generator v3's causal one (``CausalParticipant``); a lab's own calibration block
(a recording plus what the robot did) becomes the same windows and labels.

The robot is the scripted expert with a per-episode action noise sigma ~ U(0, 1.2) and a share of
uniformly random actions ~ U(0, 0.5), seeded by ``seed``. Each participant's member is a
``lda`` decoder (ridge for continuous error, shrinkage LDA for classes) fitted on their own session;
the fallback for anyone else is fitted on every session. The artifact records it (field ``delay_s``): the closed
loop refuses to credit its windows at another delay (loop/feedback.py).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from neuroloop_nodes.configbase import (ConfigError, ConfigSection, add_config_options, check_choice, check_enum,
                                        check_range, config_from_options)
from neuroloop_nodes.defaults import (CALIBRATION_EPISODES, HAEMODYNAMIC_DELAY_S, INTERACTION_TASK,
                                      PARTICIPANT_STRIDE_STEPS, WINDOW_STRIDE_SAMPLES)
from neuroloop_nodes.types import INTERACTION_TASKS, Granularity

__all__ = ["CalibrationConfig", "calibration_episodes", "watch_windows", "watch_session", "fit_watch_bundle", "main"]


@dataclass
class CalibrationConfig(ConfigSection):
    """A calibration session: what each participant watches and what the decoder fitted on it reads."""

    granularity: str = "continuous"  # the decoder's output: continuous (the step's action error), ternary or binary
    # a window is about the step this long before its end (default: the closed loop's own, which refuses a
    # decoder fitted at another; the artifact records it as field 'delay_s')
    haemodynamic_delay_s: float = HAEMODYNAMIC_DELAY_S
    episodes: int = CALIBRATION_EPISODES  # calibration robot episodes each participant watches
    seed: int = 1  # the scripted robot's noise and the decoders' fits
    participants: str = ""  # comma-separated ids (empty: every participant of the task)
    task: str = INTERACTION_TASK  # the interaction task whose participants watch: passive or active
    # > 0: the sequence decoder, each window read beside the LAGS windows before it in its episode
    # (decoders/sequence.py; continuous only)
    lags: int = 0

    RENAMED = {"delay_s": "haemodynamic_delay_s"}  # the closed loop's and the replay's name for it

    def validate(self) -> None:
        check_enum("granularity", self.granularity, Granularity)
        check_range("haemodynamic_delay_s", self.haemodynamic_delay_s, 0.0, 60.0)
        check_range("episodes", self.episodes, 1)
        check_choice("task", self.task, INTERACTION_TASKS)
        check_range("lags", self.lags, 0)

    def artifact_extra(self, dataset) -> dict:
        """What the fitted decoder's artifact records of its session (the loop checks ``delay_s``)."""
        return {"dataset": str(dataset), "task": self.task, "synthetic_data": True, "delay_s": self.haemodynamic_delay_s,
                "calibration_episodes": self.episodes, "seed": self.seed}


def calibration_episodes(env, n: int, seed: int) -> list:
    """``n`` robot episodes of the noisy scripted expert (the module docstring), seeded."""
    # lazy: sim.expert loads MuJoCo's helpers; importing this module does not
    from neuroloop_nodes.sim.expert import expert_action

    rng = np.random.default_rng([seed, 41])
    out = []
    for i in range(n):
        sigma, p_random = rng.uniform(0.0, 1.2), rng.uniform(0.0, 0.5)

        def policy(o, ag, g):
            a = expert_action(o, g) + sigma * rng.standard_normal(4)
            return np.clip(rng.uniform(-1, 1, 4) if rng.random() < p_random else a, -1, 1)

        out.append(env.rollout(policy, seed=int(rng.integers(2**31)), episode_id=i))
    return out


def watch_windows(marker: dict, demos: list, windows, participant: str, episodes: list, seed: int,
                  delay_s: float, stride_steps: int = PARTICIPANT_STRIDE_STEPS) -> list:
    """The windows (sources/base.py WindowOut, in order, with episode and step) of ``participant``
    watching ``episodes``."""
    # lazy: sources.participant loads pandas; importing this module does not
    from neuroloop_nodes.sources.participant import CausalParticipant, clock_after_recording

    p = CausalParticipant(marker, demos, participant, stride_steps=stride_steps, seed=seed, spec=windows.spec,
                          delay_s=delay_s, t0=clock_after_recording(windows.end_time[windows.participant == participant]))
    out, n = [], 0
    for e in episodes:
        got = p.react(e, n)
        n += len(got)
        out += got
    if not out:
        raise ValueError(f"participant {participant}: no window came of {len(episodes)} calibration episodes")
    return out


def watch_session(marker: dict, demos: list, windows, participant: str, episodes: list, seed: int,
                  delay_s: float, stride_steps: int = PARTICIPANT_STRIDE_STEPS):
    """(features (N, F), labels {granularity: (N,)}) of ``participant`` watching ``episodes``."""
    out = watch_windows(marker, demos, windows, participant, episodes, seed, delay_s, stride_steps)
    return (np.stack([w.features for w in out]),
            {g.value: np.array([w.labels[g.value] for w in out], np.float64) for g in Granularity})


def fit_watch_bundle(dataset: str | Path, cfg: CalibrationConfig, progress: bool = False):
    """A per-participant bundle (fitting ``watch``) from calibration sessions of generator v3's participants;
    with ``cfg.lags`` > 0, the sequence decoder (decoders/sequence.py) on the same sessions."""
    granularity, delay_s, episodes, seed, task, lags = (cfg.granularity, cfg.haemodynamic_delay_s, cfg.episodes, cfg.seed,
                                                        cfg.task, cfg.lags)
    participants = [p for p in cfg.participants.split(",") if p]
    # lazy: these load pandas, scikit-learn and MuJoCo; importing this module does not
    from neuroloop_nodes.data.demonstrations import load_demonstrations
    from neuroloop_nodes.data.loader import SYNTHETIC_MARKER, load_dataset
    from neuroloop_nodes.decoders.evaluation import dataset_windows
    from neuroloop_nodes.decoders.lda import LDAConfig, LDADecoder
    from neuroloop_nodes.decoders.per_participant import Member, PerParticipantDecoder
    from neuroloop_nodes.sim.fetch import make_env

    g = Granularity(granularity)
    marker_path = Path(dataset) / SYNTHETIC_MARKER
    if not marker_path.is_file():
        raise ConfigError(f"{dataset}: no {SYNTHETIC_MARKER}; a calibration session needs generator v3's causal "
                          "participants (`./nl decoders generate DIR --preset v3`)")
    marker = json.loads(marker_path.read_text())
    if marker.get("generator") != 3 or "physiology" not in marker:
        raise ConfigError(f"{marker_path}: not of generator v3 (no 'physiology'); generate one with --preset v3")
    suffix = "_RP" if task == "active" else "_RW"
    known = sorted(k[:-3] for k in marker["physiology"] if k.endswith(suffix))
    want = known if not participants else [str(p).zfill(3) for p in participants]
    missing = sorted(set(want) - set(known))
    if missing:
        raise ConfigError(f"participants {missing}: {marker_path} has {task} participants {known}")
    windows = dataset_windows(load_dataset(dataset, task), stride=WINDOW_STRIDE_SAMPLES)
    demos = load_demonstrations(dataset, task)
    eps = calibration_episodes(make_env("FetchPickAndPlace-v4"), episodes, seed)
    if lags > 0:
        return _fit_sequence(marker, demos, windows, want, eps, seed, delay_s, g, lags, progress)
    members, xs, ys = {}, [], []
    for i, pid in enumerate(want):
        x, labels = watch_session(marker, demos, windows, pid, eps, seed * 1000 + i, delay_s)
        y = labels[g.value]
        members[pid] = Member(LDADecoder(granularity=g, config=LDAConfig(seed=seed)).fit(x, y))
        members[pid].model.trained_on = [pid]
        xs.append(x)
        ys.append(y)
        if progress:
            print(f"calibration session {pid}: {len(y)} windows", file=sys.stderr, flush=True)
    everyone = LDADecoder(granularity=g, config=LDAConfig(seed=seed)).fit(np.concatenate(xs), np.concatenate(ys))
    everyone.trained_on = list(want)
    return PerParticipantDecoder(g, "watch", members, everyone)


def _fit_sequence(marker, demos, windows, participants, eps, seed, delay_s, g, lags, progress):
    """The sequence decoder: per participant, ridge on the lagged features of their calibration session
    (the same windows, seeds and labels as the bundle's members)."""
    # lazy: decoders.sequence loads scikit-learn when it fits
    from neuroloop_nodes.decoders.sequence import SequenceDecoder, fit_ridge, stack_lags

    if g is not Granularity.CONTINUOUS:
        raise ConfigError(f"--lags: the sequence decoder decodes the continuous error only, not {g.value!r}")
    members, xs, ys = {}, [], []
    for i, pid in enumerate(participants):
        ws = watch_windows(marker, demos, windows, pid, eps, seed * 1000 + i, delay_s)
        x = stack_lags(np.stack([w.features for w in ws]), np.array([w.episode_id for w in ws]), lags)
        y = np.array([w.labels[g.value] for w in ws], np.float64)
        members[pid] = fit_ridge(x, y)
        xs.append(x)
        ys.append(y)
        if progress:
            print(f"calibration session {pid}: {len(y)} windows (sequence, {lags} lags)", file=sys.stderr, flush=True)
    return SequenceDecoder(g, lags, members, fit_ridge(np.concatenate(xs), np.concatenate(ys)), windows.spec)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="neuroloop-decoders calibrate", description=__doc__.splitlines()[0])
    ap.add_argument("dataset", help="a generator-v3 dataset (its participants watch the calibration episodes)")
    ap.add_argument("--out", required=True, help="artifact path without suffix")
    add_config_options(ap, CalibrationConfig, "calibration session")
    a = ap.parse_args(argv)
    try:
        cfg = config_from_options(a, CalibrationConfig)
        dec = fit_watch_bundle(a.dataset, cfg, progress=True)
    except (ConfigError, ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("stopped (Ctrl-C): no artifact written", file=sys.stderr)
        return 130
    path = dec.save(a.out, extra=cfg.artifact_extra(a.dataset))
    print(f"saved {cfg.granularity} calibration-session {'sequence ' if cfg.lags else ''}decoder ({len(dec.members)} "
          f"participants, delay {cfg.haemodynamic_delay_s:g} s{f', {cfg.lags} lags' if cfg.lags else ''}) "
          f"to {path} (+ .json)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
