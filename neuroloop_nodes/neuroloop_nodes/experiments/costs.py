"""What a sweep's trials cost: measured where they ran, predicted where they have not, packed onto cores.

    model = CostModel.for_sweep(trials, store, tables=["docs/results/signal/matched/time.csv"])
    order = model.order(pending)                       # longest predicted first
    plan = pack([model.predict(t).cpu_s for t in order], workers=2)

A trial's cost is its process CPU seconds: the same work costs about the same CPU whatever else
shares the machine, where wall time does not (and a trial runs on one torch thread, one core).
Measured costs come from finished trials' ``status.json`` (``cpu_s``, written by the runner) and from
cost tables (CSV files with a ``run`` or ``trial`` column and a ``process_cpu_s`` or ``cpu_s`` column,
as ``docs/results/*/time.csv`` are). A pending trial is predicted, in this order, by the mean of the
measured trials of its arm (its name without the ``-s<seed>`` suffix), by the mean of those at its
number of updates per env step, or by ``projected_s`` (env steps and updates timed at fixed rates),
scaled by how far measured trials ran from that projection.

Packing is longest-processing-time first: with a queue in that order, each worker taking the next
trial when it frees up, the last trial to start is a short one, so the sweep's wall time is within
4/3 of the best possible (Graham's bound) where spec order can leave one long trial running alone at
the end. ``pack`` simulates that queue and gives the wall time it predicts.
"""

from __future__ import annotations

import csv
import heapq
import re
from dataclasses import dataclass
from pathlib import Path
from statistics import mean, median
from typing import Iterable

from neuroloop_nodes.configbase import ConfigError

__all__ = ["arm_key", "Cost", "CostModel", "Packing", "pack", "projected_s", "read_cost_rows", "read_cost_table"]

# the rates `sweep_cli cost` assumes without --measure (a 2-core EPYC, one torch thread)
ENV_STEP_S = 1.6e-3
UPDATE_S = 12.0e-3

_SEED = re.compile(r"-s\d+$")


def arm_key(name: str) -> str:
    """The trial's arm: its name without the seed (trial names end in ``-s<seed>``)."""
    return _SEED.sub("", name)


def projected_s(trial, env_step_s: float = ENV_STEP_S, update_s: float = UPDATE_S) -> float:
    """Single-thread seconds for the trial's whole budget: env steps, gradient steps, evaluations."""
    c = trial.learner_config()
    steps = c.total_steps
    ups = steps * c.schedule.updates_per_step(c.max_episode_steps)
    evals = steps // c.eval.every_steps + 1
    return steps * env_step_s + ups * update_s + evals * c.eval.n_episodes * c.max_episode_steps * env_step_s * 0.8


def _rate(trial) -> float:
    c = trial.learner_config()
    return round(c.schedule.updates_per_step(c.max_episode_steps), 6)


@dataclass(frozen=True)
class Cost:
    cpu_s: float
    source: str  # "measured", "arm" (its arm's mean), "rate" (its update rate's mean), "projected"


def read_cost_table(path: str | Path) -> dict[str, float]:
    """``{trial name: CPU seconds}`` from a CSV with a ``run``/``trial`` and a ``process_cpu_s``/``cpu_s`` column."""
    return {name: cpu for name, (cpu, _) in read_cost_rows(path).items()}


def read_cost_rows(path: str | Path) -> dict[str, tuple[float, int | None]]:
    """``{trial name: (CPU seconds, env steps it ran or None)}``; the steps from a ``last_step`` or
    ``env_steps`` column where the table has one."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"cost table {path}: no such file")
    try:
        with path.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
    except (UnicodeDecodeError, csv.Error) as exc:
        raise ConfigError(f"cost table {path}: not a CSV text file ({exc})") from None
    cols = {c for c in rows[0] if c is not None} if rows else set()  # None: a row's cells beyond the header
    name_col = next((c for c in ("trial", "run") if c in cols), None)
    cost_col = next((c for c in ("cpu_s", "process_cpu_s") if c in cols), None)
    if name_col is None or cost_col is None:
        raise ConfigError(f"cost table {path}: expected a 'trial' or 'run' column and a 'cpu_s' or 'process_cpu_s' "
                          f"column, found {sorted(cols) or 'no header'}")
    steps_col = next((c for c in ("last_step", "env_steps") if c in cols), None)
    out = {}
    for i, r in enumerate(rows, start=2):
        try:
            v = float(r[cost_col])
        except (TypeError, ValueError):
            raise ConfigError(f"cost table {path} line {i}: {cost_col} must be a number of seconds, "
                              f"got {r[cost_col]!r}") from None
        try:
            steps = int(float(r[steps_col])) if steps_col and r[steps_col] not in ("", None) else None
        except (TypeError, ValueError):
            raise ConfigError(f"cost table {path} line {i}: {steps_col} must be a number of env steps, "
                              f"got {r[steps_col]!r}") from None
        if v <= 0:
            raise ConfigError(f"cost table {path} line {i}: {cost_col} must be > 0, got {v}")
        out[r[name_col]] = (v, steps if steps and steps > 0 else None)
    return out


class CostModel:
    """Measured CPU seconds per trial name; predictions for the rest (see the module docstring)."""

    def __init__(self, trials: Iterable, measured: dict[str, float] | None = None) -> None:
        self._trials = {t.name: t for t in trials}
        self._rate = {}
        self._projected = {}
        self.measured: dict[str, float] = {}
        for name, s in (measured or {}).items():
            self.add(name, s)

    @classmethod
    def for_sweep(cls, trials, store=None, tables: Iterable[str | Path] = ()) -> "CostModel":
        """Costs from cost tables, then from the store's finished trials (which win: measured here). A
        table's trial that ran more env steps than this sweep's budget for its arm (``--set total_steps``)
        is scaled to the budget by its CPU seconds per env step."""
        trials = list(trials)
        budget = {arm_key(t.name): t.learner_config().total_steps for t in trials}
        only = set(budget.values())
        measured: dict[str, float] = {}
        for tab in tables:
            for name, (cpu, steps) in read_cost_rows(tab).items():
                b = budget.get(arm_key(name), next(iter(only)) if len(only) == 1 else None)
                measured[name] = cpu * b / steps if steps and b and b < steps else cpu
        if store is not None:
            for t in trials:
                st = store.status(t.name)
                if st.get("status") == "done" and st.get("cpu_s"):
                    measured[t.name] = float(st["cpu_s"])
        return cls(trials, measured)

    def add(self, name: str, cpu_s: float) -> None:
        """A measurement (a finished trial); later predictions use it."""
        self.measured[name] = float(cpu_s)

    def _rate_of(self, name: str) -> float | None:
        if name not in self._rate:
            t = self._trials.get(name)
            self._rate[name] = _rate(t) if t is not None else None
        return self._rate[name]

    def _projection(self, t) -> float:
        if t.name not in self._projected:
            self._projected[t.name] = projected_s(t)
        return self._projected[t.name]

    def peers(self, trial) -> tuple[list[float], str]:
        """The measured costs a trial is predicted from: its arm's seeds ("arm"), else the trials at its
        update rate ("rate"), else none ("projected")."""
        arm = arm_key(trial.name)
        same = [s for n, s in self.measured.items() if arm_key(n) == arm]
        if same:
            return same, "arm"
        rate = self._rate_of(trial.name)
        same = [s for n, s in self.measured.items() if n in self._trials and self._rate_of(n) == rate]
        return (same, "rate") if same else ([], "projected")

    def predict(self, trial) -> Cost:
        if trial.name in self.measured:
            return Cost(self.measured[trial.name], "measured")
        same, source = self.peers(trial)
        if same:
            return Cost(mean(same), source)
        # scaled by measured/projected of the trials measured in this sweep (a stop-at-success trial
        # runs a fraction of its budget; this CPU is not the projection's)
        ratios = [s / self._projection(self._trials[n]) for n, s in self.measured.items() if n in self._trials]
        return Cost(self._projection(trial) * (median(ratios) if ratios else 1.0), "projected")

    def order(self, trials: list) -> list:
        """Longest predicted first; equal costs keep their order (a stable sort)."""
        return sorted(trials, key=lambda t: -self.predict(t).cpu_s)

    def sources(self, trials: list) -> dict[str, int]:
        out: dict[str, int] = {}
        for t in trials:
            s = self.predict(t).source
            out[s] = out.get(s, 0) + 1
        return out


@dataclass(frozen=True)
class Packing:
    workers: int
    wall_s: float  # predicted: when the last trial ends
    cpu_s: float  # every trial's cost, summed
    longest_s: float

    @property
    def busy(self) -> float:
        """Share of the workers' time the trials fill (1.0: none idles before the end)."""
        return self.cpu_s / (self.wall_s * self.workers) if self.wall_s > 0 else 0.0

    def as_dict(self) -> dict:
        return {"workers": self.workers, "wall_hours": round(self.wall_s / 3600, 3),
                "cpu_hours": round(self.cpu_s / 3600, 3), "longest_trial_hours": round(self.longest_s / 3600, 3),
                "workers_busy": round(self.busy, 3)}


def pack(costs: list[float], workers: int) -> Packing:
    """The wall time of running ``costs`` in this order on ``workers``, each worker taking the next
    trial as it frees up (what the local pool and the Ray runner do)."""
    if workers < 1:
        raise ConfigError(f"workers must be >= 1, got {workers}")
    free = [0.0] * min(workers, max(len(costs), 1))
    heapq.heapify(free)
    end = 0.0
    for c in costs:
        start = heapq.heappop(free)
        end = max(end, start + c)
        heapq.heappush(free, start + c)
    return Packing(workers, end, float(sum(costs)), max(costs, default=0.0))
