"""The update schedule's one owner: when update cycles fall due and what a cycle costs.

``ScheduleConfig`` is the setting (a section of ``LearnerConfig``); ``UpdateSchedule`` counts online
(and, with ``updates_during_injection``, injected) episodes or env steps and says how many update
cycles are due. The learner, the trainer's pipelined loop, the graph's learner node, the report and
the benchmarks all read the schedule through these two, so "every N episodes or steps" is
interpreted in one place. Episode length is the caller's (the run's ``max_episode_steps``), never
assumed.
"""

from __future__ import annotations

from dataclasses import dataclass

from neuroloop_nodes.configbase import ConfigError, ConfigSection, check_choice, check_range

__all__ = ["SCHEDULE_PRESETS", "ScheduleConfig", "UpdateSchedule"]


SCHEDULE_PRESETS = {
    # Santaniello et al.: every 20 episodes, 10 gradient steps and one soft target update.
    "paper": dict(unit="episodes", every=20, gradient_steps=10),
    # Andrychowicz et al. (HER): 40 gradient steps and one target update per 100 env steps
    # (per worker: 2 episodes of 50 steps per cycle).
    "her": dict(unit="steps", every=100, gradient_steps=40),
    # ./nl up's: the paper's cycle 5x as often (0.05 updates per env step); Baseline reaches 0.5
    # 3-4x sooner in env steps than at the paper's (docs/results/effect, "The update schedule").
    "every4": dict(unit="episodes", every=4, gradient_steps=10),
}


@dataclass
class ScheduleConfig(ConfigSection):
    """Every ``every`` online episodes (or env steps), run ``gradient_steps``
    gradient steps, then one soft target update. Counted on online data only:
    injecting demonstrations does not trigger updates by itself."""

    unit: str = "episodes"
    every: int = 20
    gradient_steps: int = 10
    warmup_transitions: int = 0  # no updates until the buffer holds this many transitions
    # Pipelined actor-learner (trainer only): while the due cycles train in a
    # second thread, the next cycle's episodes are collected with the policy
    # frozen at the previous sync; data joins the buffer at the sync. Same
    # update-to-data ratio, deterministic, one cycle of policy lag.
    overlap: bool = False
    # With overlap: the cycle's episodes are collected by this many envs in
    # parallel threads (MuJoCo's mj_step releases the GIL: two threads step
    # 2.0x one on a 2-core EPYC); each env has its own seed (seed + k) and
    # exploration noise stream, the episodes join in a fixed order, so a run
    # is still deterministic. Same update-to-data ratio.
    collectors: int = 1
    # Run the schedule's update cycles while demonstrations are injected too,
    # counting injected episodes/steps (the reference trains 10 steps per 20
    # injected episodes); False = injection adds data only. Not measured separately
    # (160 gradient steps for the 324 passive episodes); the reference's.
    updates_during_injection: bool = True

    def validate(self) -> None:
        check_choice("schedule.unit", self.unit, ("episodes", "steps"))
        check_range("schedule.every", self.every, 1)
        check_range("schedule.gradient_steps", self.gradient_steps, 0)
        check_range("schedule.warmup_transitions", self.warmup_transitions, 0)
        check_range("schedule.collectors", self.collectors, 1, 64)
        if self.collectors > 1 and not self.overlap:
            raise ConfigError(f"parameter 'schedule.collectors' is {self.collectors} but 'schedule.overlap' is false: "
                              "parallel collectors fill a pipelined cycle; set schedule.overlap: true or collectors: 1")

    @classmethod
    def preset(cls, name: str) -> "ScheduleConfig":
        if name not in SCHEDULE_PRESETS:
            raise ConfigError(f"schedule preset must be one of {list(SCHEDULE_PRESETS)}, got {name!r}")
        return cls(**SCHEDULE_PRESETS[name])

    def updates_per_step(self, episode_steps: int) -> float:
        """Gradient steps per online env step (the update-to-data ratio) with episodes of ``episode_steps``
        env steps (the run's ``max_episode_steps``: no episode length is assumed here)."""
        steps = self.every * (1 if self.unit == "steps" else episode_steps)
        return self.gradient_steps / steps


class UpdateSchedule:
    """Counts the data an update schedule runs on and hands out the cycles that fall due.

    ``pending`` (online) and ``pending_injected`` (demonstrations, with ``updates_during_injection``)
    are units since the last cycle: episodes, or env steps with ``unit: steps``. A cycle that falls
    due while the buffer is below warm-up (``ready`` false) is dropped, not postponed. Both counters
    travel in the learner's checkpoint, so a resumed run runs the cycles that were due when it stopped.
    """

    def __init__(self, cfg: ScheduleConfig) -> None:
        self.cfg = cfg
        self.pending = 0
        self.pending_injected = 0

    def units(self, episode_steps: int) -> int:
        """What one episode of ``episode_steps`` env steps adds to the count."""
        return 1 if self.cfg.unit == "episodes" else int(episode_steps)

    def add_online(self, episode_steps: int) -> None:
        self.pending += self.units(episode_steps)

    def take_due(self, ready: bool) -> int:
        """The online cycles due now, taken off the count; how many of them run (``ready``: the buffer
        is past warm-up)."""
        n = 0
        while self.pending >= self.cfg.every:
            self.pending -= self.cfg.every
            n += self._runs(ready)
        return n

    def add_injected(self, episode_steps: int, ready: bool) -> int:
        """An injected demonstration episode: with ``updates_during_injection`` it counts like an
        online one (the reference trains 10 steps per 20 injected episodes); the cycles due now."""
        if not self.cfg.updates_during_injection:
            return 0
        self.pending_injected += self.units(episode_steps)
        n = 0
        while self.pending_injected >= self.cfg.every:
            self.pending_injected -= self.cfg.every
            n += self._runs(ready)
        return n

    def _runs(self, ready: bool) -> int:
        return 1 if ready and self.cfg.gradient_steps > 0 else 0

    def episodes_per_cycle(self, episode_steps: int) -> int:
        """Online episodes between two cycles (at least 1): what the pipelined trainer collects while
        the due cycles train."""
        return self.cfg.every if self.cfg.unit == "episodes" else -(-self.cfg.every // int(episode_steps))
