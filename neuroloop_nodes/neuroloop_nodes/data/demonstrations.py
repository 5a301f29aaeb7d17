"""Demonstration episodes (what the learner injects) from TaskData pickles.

``load_demonstrations`` turns each session's TaskData into ``types.Episode``
objects with per-step ground-truth labels (``Episode.labels``) and task-clock
``step_times``. Labels come from the pickle when it stores them (synthetic
data); otherwise they are computed here with the scripted expert as the
dataset defines them (``data.labels``: whole-action deviation, outcome,
calibrated ternary threshold, the chosen stamping). Continuous labels are
min-max normalised jointly over the loaded episodes.

Episode ids are unique across a dataset (``data.alignment.episode_id``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from neuroloop_nodes.data.alignment import episode_id
from neuroloop_nodes.data.labels import Stamping, calibrate_threshold, episode_labels, normalise_continuous
from neuroloop_nodes.data.errors import DataFormatError
from neuroloop_nodes.data.loader import SESSION_CONDITIONS, index_files, pick_file, resolve_root
from neuroloop_nodes.data.taskdata import TaskData, read_taskdata
from neuroloop_nodes.sim.expert import action_deviations
from neuroloop_nodes.types import Episode, InteractionTask


def read_task_sessions(dataset_dir, task=InteractionTask.POOLED, participants=None):
    """[(pid, cond, TaskData)] for the valid TaskData files; plus [(what, why)] skipped."""
    root = resolve_root(dataset_dir)
    task = InteractionTask(task)
    conds = [c for c, t in SESSION_CONDITIONS.items() if task is InteractionTask.POOLED or t is task]
    want = None if participants is None else {str(p).zfill(3) for p in participants}
    out, skipped = [], []
    for key, files in sorted(index_files(root).items()):
        pid, cond = key.split("_")
        if cond not in conds or (want is not None and pid not in want) or "TaskData" not in files:
            continue
        notes: list[str] = []
        path = pick_file(files["TaskData"], "TaskData", notes)
        try:
            out.append((pid, cond, read_taskdata(path)))
        except DataFormatError as exc:
            skipped.append((key, str(exc)))
    return out, skipped


def load_demonstrations(dataset_dir: str | Path, task: InteractionTask | str = InteractionTask.PASSIVE,
                        participants: list | None = None, stamping: Stamping | str = Stamping.EPISODE,
                        ternary_thresholds: dict[str, float] | None = None,
                        skipped: list | None = None) -> list[Episode]:
    """All demonstration episodes of a task as ``Episode`` (source='demonstration').

    ternary_thresholds (per condition code) are used only when labels must be
    computed; by default they are calibrated on the loaded episodes (median
    accumulated deviation of the failed ones). Invalid sessions are skipped
    and, if a list is passed as ``skipped``, appended to it as (what, why).
    """
    sessions, skip = read_task_sessions(dataset_dir, task, participants)
    if skipped is not None:
        skipped.extend(skip)
    devs: dict[tuple, np.ndarray] = {}
    for pid, cond, td in sessions:
        for e in td.episodes:
            if "binary" not in e.labels:
                devs[(pid, cond, e.index)] = action_deviations(e.actions, e.states[:-1], e.desired_goal)
    thr = dict(ternary_thresholds or {})
    for cond in {c for _, c, _ in sessions}:
        if cond not in thr:
            failed = [d.sum() for (p, c, i), d in devs.items() if c == cond
                      and not _episode(sessions, p, c, i).successes[-1]]
            thr[cond] = calibrate_threshold(np.asarray(failed))
    episodes = []
    for pid, cond, td in sessions:
        for e in td.episodes:
            labels = (dict(e.labels) if "binary" in e.labels else
                      episode_labels(devs[(pid, cond, e.index)], bool(e.successes[-1]), thr[cond], stamping))
            labels = {k: (np.asarray(v, np.int64) if k != "continuous" else np.asarray(v, np.float64))
                      for k, v in labels.items()}
            ep = Episode(
                obs=e.states.astype(np.float32), achieved_goal=e.achieved_goals.astype(np.float32),
                desired_goal=e.desired_goal.astype(np.float32), actions=np.clip(e.actions, -1, 1).astype(np.float32),
                rewards=e.rewards.astype(np.float32), successes=e.successes.astype(bool),
                episode_id=episode_id(pid, cond, e.index), source="demonstration", participant=pid,
                step_times=e.times[1:].astype(np.float64), labels=labels)
            ep.validate(where=f"{td.path.name} episode {e.index}")
            episodes.append(ep)
    norm, _ = normalise_continuous([ep.labels["continuous"] for ep in episodes])
    for ep, c in zip(episodes, norm):
        ep.labels["continuous"] = c.astype(np.float32)
    return episodes


def _episode(sessions, pid, cond, index):
    for p, c, td in sessions:
        if p == pid and c == cond:
            return td.episodes[[e.index for e in td.episodes].index(index)]
    raise KeyError((pid, cond, index))


__all__ = ["load_demonstrations", "episode_id", "read_task_sessions", "TaskData"]
