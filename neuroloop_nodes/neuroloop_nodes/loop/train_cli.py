"""Command line for the learner: ``python -m neuroloop_nodes.loop.train_cli`` (console script ``neuroloop-learn``).

  train      train in-process (progress bar, results.csv, checkpoint.pt)
             --config FILE (YAML, LearnerConfig keys) --set key=value ...
             --schedule paper|her --out DIR --resume
             --feedback MODE --dataset DIR --decoder ARTIFACT [closed-loop options]: with a simulated
             participant's decoded (or control) feedback, the closed loop in this process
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

from neuroloop_nodes.agent.config import ConfigError, LearnerConfig
from neuroloop_nodes.agent.schedule import SCHEDULE_PRESETS
from neuroloop_nodes.configbase import config_from_options, given_options
from neuroloop_nodes.loop.cli_config import build_config
from neuroloop_nodes.loop.inprocess import ARMS, ClosedLoopConfig, add_closed_loop_options
from neuroloop_nodes.loop.inprocess import run as run_closed_loop
from neuroloop_nodes.fileio import WriteError
from neuroloop_nodes.sim.fetch import make_env

__all__ = ["main"]


def _add_config_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", help="YAML file with LearnerConfig keys")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one key, dotted (e.g. --set ddpg.batch_size=128); repeatable")
    p.add_argument("--schedule", choices=sorted(SCHEDULE_PRESETS), help="update schedule preset")


def _closed_loop(args) -> int:
    """``train --feedback MODE``: the closed loop in this process (loop/inprocess.py): the trainer's robot
    with a simulated participant and a decoder, its options generated from ClosedLoopConfig."""
    if args.resume or args.run_name:
        raise ConfigError("--resume and --run-name are the trainer's: the closed loop in one process runs whole")
    if args.feedback not in ARMS:
        raise ConfigError(f"--feedback must be one of {list(ARMS)}, got {args.feedback!r}")
    missing = [f for f, v in (("--dataset", args.dataset), ("--decoder", args.decoder)) if not v]
    if missing:
        raise ConfigError(f"train --feedback {args.feedback} needs {' and '.join(missing)}")
    cfg = build_config(args.config, [*args.set, f"augmentation.online_labels={args.feedback}"], args.schedule)
    return run_closed_loop(cfg, args.out, args.dataset, args.decoder, config_from_options(args, ClosedLoopConfig),
                           args.feedback, progress=not args.no_progress)


def _train(args) -> int:
    out = Path(args.out)
    if args.resume and not args.config and (out / "config.yaml").is_file():
        args.config = str(out / "config.yaml")
    cfg = build_config(args.config, args.set, args.schedule)  # a bad setting is refused before torch loads
    # lazy: loop.trainer loads torch (2-4 s); importing this module does not
    from neuroloop_nodes.loop.trainer import Trainer

    trainer = Trainer(cfg, out, progress=not args.no_progress, run_name=args.run_name)
    agent = trainer.learner.agent
    if cfg.ddpg.precision == "auto":
        print(f"ddpg.precision: {agent.precision} ({agent.precision_reason})", file=sys.stderr)
    if args.resume:
        if trainer.checkpoint_path.is_file():
            trainer.resume()
        else:
            print(f"no checkpoint at {trainer.checkpoint_path}; starting fresh", file=sys.stderr)
    status = trainer.run()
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
    res = learner.evaluate(env, args.episodes, args.seed)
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
    p.add_argument("--feedback", default="off", metavar="MODE",
                   help=f"online feedback from a simulated participant, in this process: {', '.join(ARMS)} (off, the "
                        "default: the trainer alone); then --dataset and --decoder are needed and the closed loop's "
                        "options below are taken")
    add_closed_loop_options(p, required=False)
    p.set_defaults(func=_train)
    p = sub.add_parser("evaluate", help="evaluate a checkpoint")
    p.add_argument("checkpoint")
    p.add_argument("--episodes", type=int, default=None)
    p.add_argument("--seed", type=int, default=None)
    p.set_defaults(func=_evaluate)
    p = sub.add_parser("config", help="print the resolved configuration")
    _add_config_args(p)
    p.set_defaults(func=_config)
    args = parser.parse_args(argv)
    closed = args.cmd == "train" and args.feedback != "off"
    if args.cmd == "train" and not closed:
        loose = given_options(args, ClosedLoopConfig) + [f for f in ("--dataset", "--decoder") if getattr(args, f[2:])]
        if loose:
            parser.error(f"{' '.join(loose)}: the closed loop's options go with train --feedback MODE")

    try:
        return _closed_loop(args) if closed else args.func(args)
    except WriteError as exc:
        print(f"error: {exc}; the last complete checkpoint and results are intact: free space, then rerun with "
              "--resume", file=sys.stderr)
        return 4
    except (ConfigError, ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
