"""Command line for the learner: ``python -m neuroloop_nodes.loop.train_cli`` (console script ``neuroloop-learn``).

  train      train in-process (progress bar, results.csv, checkpoint.pt)
             --config FILE (YAML, LearnerConfig keys) --set key=value ...
             --schedule paper|her --out DIR --resume
             --feedback MODE (= --set feedback.mode=MODE) --dataset DIR --decoder ARTIFACT [participant
             options]: with a simulated participant's decoded (or control) feedback, the closed loop in
             this process (loop/feedback.py)
  evaluate   evaluate a checkpoint on the fixed seed set
  config     print the default (or resolved) configuration as YAML

Exit codes: 0 done, 2 bad input (config/checkpoint/data), 4 a file could not be
written (e.g. the disk is full: the last complete checkpoint and results.csv are
intact; free space and rerun with --resume), 130 interrupted (a checkpoint was
written; rerun with --resume to continue).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import yaml

from neuroloop_nodes.agent.config import FEEDBACK_MODES, ConfigError, EvalConfig, LearnerConfig
from neuroloop_nodes.agent.schedule import SCHEDULE_PRESETS
from neuroloop_nodes.configbase import add_config_options, config_from_options, given_options, given_values
from neuroloop_nodes.fileio import atomic_write_text
from neuroloop_nodes.loop.cli_config import build_config
from neuroloop_nodes.loop.feedback import ClosedLoopConfig
from neuroloop_nodes.fileio import WriteError
from neuroloop_nodes.sim.fetch import make_env

__all__ = ["main"]


def _add_config_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", help="YAML file with LearnerConfig keys")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one key, dotted (e.g. --set ddpg.batch_size=128); repeatable")
    p.add_argument("--schedule", choices=sorted(SCHEDULE_PRESETS), help="update schedule preset")


def _train(args) -> int:
    """``train``: the trainer alone, or with ``--feedback MODE`` (``feedback.mode`` not off) the closed loop
    in this process, its participant's options generated from ClosedLoopConfig."""
    out = Path(args.out)
    if args.resume and not args.config and (out / "config.yaml").is_file():
        args.config = str(out / "config.yaml")
    cfg = build_config(args.config, args.set, args.schedule)  # a bad setting is refused before torch loads
    if args.feedback is not None:
        cfg = cfg.with_overrides({"feedback.mode": args.feedback})
    participant = config_from_options(args, ClosedLoopConfig, "closed_loop")
    if cfg.feedback.on:
        if args.resume or args.run_name:
            raise ConfigError("--resume and --run-name are the trainer's: the closed loop in one process runs whole")
    else:
        loose = given_options(args, ClosedLoopConfig)
        if loose:
            raise ConfigError(f"{' '.join(loose)}: the participant's options go with --feedback MODE "
                              f"({', '.join(FEEDBACK_MODES[1:])})")
    # lazy: loop.trainer loads torch (2-4 s); importing this module does not
    from neuroloop_nodes.loop.trainer import Trainer

    trainer = Trainer(cfg, out, progress=not args.no_progress, run_name=args.run_name,
                      tensorboard=not cfg.feedback.on, participant=participant)
    agent = trainer.learner.agent
    if cfg.ddpg.precision == "auto":
        print(f"ddpg.precision: {agent.precision} ({agent.precision_reason})", file=sys.stderr)
    if args.resume:
        if trainer.checkpoint_path.is_file():
            trainer.resume()
        else:
            print(f"no checkpoint at {trainer.checkpoint_path}; starting fresh", file=sys.stderr)
    status = trainer.run()
    if trainer.online is not None:  # what the participant's windows were and did
        summary = trainer.feedback_summary(status)
        atomic_write_text(out / "closed_loop.json", json.dumps(summary, indent=1, sort_keys=True))
        print(json.dumps(summary))
        return 0 if status == "done" else 130  # interrupted (Ctrl-C): the run's files are complete
    last = trainer.rows[-1] if trainer.rows else {}
    print(json.dumps({"status": status, "env_steps": trainer.learner.env_steps,
                      "success_rate": last.get("success_rate"), "results": str(trainer.results_path),
                      "checkpoint": str(trainer.checkpoint_path)}))
    return 0 if status == "done" else 130


def _evaluate(args) -> int:
    # lazy: agent.learner loads torch; importing this module does not
    from neuroloop_nodes.agent.learner import EnvSpec, Learner

    d = Learner.read_learner_checkpoint(args.checkpoint)
    cfg = LearnerConfig.from_dict(d["config"])
    env = make_env(cfg.env_id, cfg.max_episode_steps)
    learner = Learner(cfg, EnvSpec.from_env(env))
    d["replay"] = None  # not needed to act
    learner.load_state_dict(d)
    e = EvalConfig.from_dict({**cfg.eval.to_dict(), **given_values(args, EvalConfig)}, "eval")
    res = learner.evaluate(env, e.n_episodes, e.seed)
    print(json.dumps({"env_steps": learner.env_steps, **res.as_row()}))
    return 0


def _config(args) -> int:
    cfg = build_config(args.config, args.set, args.schedule)
    print(yaml.safe_dump(cfg.to_dict(), sort_keys=False), end="")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="neuroloop-learn", description=__doc__.split("\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("train", help="train in-process")
    _add_config_args(p)
    p.add_argument("--out", required=True, help="run directory (config.yaml, results.csv, checkpoint.pt)")
    p.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt")
    p.add_argument("--run-name", help="value of the 'run' column (default: OUT's name)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--feedback", metavar="MODE",
                   help=f"feedback.mode: online feedback from a simulated participant, in this process: "
                        f"{', '.join(FEEDBACK_MODES)} (off, the default: the trainer alone); then --dataset and "
                        "--decoder are needed and the participant's options below are taken")
    add_config_options(p, ClosedLoopConfig, "closed loop: the participant and its decoder")
    p.set_defaults(func=_train)
    p = sub.add_parser("evaluate", help="evaluate a checkpoint")
    p.add_argument("checkpoint")
    # the eval section's fields; what is not given is the checkpoint's own
    add_config_options(p, EvalConfig, "evaluation (default: the checkpoint's eval section)",
                       skip=("every_steps", "stop_at_success"))
    p.set_defaults(func=_evaluate)
    p = sub.add_parser("config", help="print the resolved configuration")
    _add_config_args(p)
    p.set_defaults(func=_config)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except WriteError as exc:
        print(f"error: {exc}; the last complete checkpoint and results are intact: free space, then rerun with "
              "--resume", file=sys.stderr)
        return 4
    except (ConfigError, ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
