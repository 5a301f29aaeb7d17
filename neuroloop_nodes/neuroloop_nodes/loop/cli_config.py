"""The command lines' configuration: a YAML file or the defaults, ``--set key=value`` overrides and a
schedule preset, in that order (``./nl learn train``, with or without ``--feedback``)."""

from __future__ import annotations

import yaml

from neuroloop_nodes.agent.config import ConfigError, LearnerConfig
from neuroloop_nodes.agent.schedule import SCHEDULE_PRESETS, ScheduleConfig

__all__ = ["build_config"]


def _parse_sets(items: list[str]) -> dict:
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ConfigError(f"--set expects key=value, got {item!r}")
        k, v = item.split("=", 1)
        value = yaml.safe_load(v)
        if isinstance(value, bool) and v.strip().lower() not in ("true", "false"):
            value = v.strip()  # YAML 1.1 reads off/on/yes/no as booleans: feedback.mode=off is the word
        out[k.strip()] = value
    return out


def build_config(config: str | None, sets: list[str] | None, schedule: str | None) -> LearnerConfig:
    """The command lines' configuration: a YAML file (or the defaults), then ``--set key=value`` overrides
    (values parsed as YAML), then a schedule preset's own keys where no ``--set`` names them."""
    cfg = LearnerConfig.from_yaml(config) if config else LearnerConfig()
    overrides = _parse_sets(sets or [])
    if schedule:
        ScheduleConfig.preset(schedule)  # validates the name
        for k, v in SCHEDULE_PRESETS[schedule].items():  # only the preset's own keys (not the profile's)
            overrides.setdefault(f"schedule.{k}", v)
    return cfg.with_overrides(overrides) if overrides else cfg
