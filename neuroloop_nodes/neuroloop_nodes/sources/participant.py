"""The simulated participant: reacts to the robot's online actions with a recorded window of their label.

For each online episode, label its actions against the scripted expert (data/labels.py
definitions: whole-action deviation, outcome, a ternary threshold calibrated on the replayed
demonstrations, continuous deviation min-max scaled by the demonstrations' range); for every
``stride_steps``-th step (and the last) draw, seeded, a recorded window of the chosen
participant that carries that step's label (continuous: one of the 20 nearest; a label the
participant never produced: the nearest label). The window names the episode and step it
reacts to, and carries the action's label as its ground truth. The node sends it after the
haemodynamic delay.
"""

from __future__ import annotations

import numpy as np

from neuroloop_nodes.configbase import ConfigError
from neuroloop_nodes.sources.base import WindowOut, from_window_set
from neuroloop_nodes.types import Episode


class SimulatedParticipant:
    def __init__(self, window_sets: list, demos: list[Episode], granularity: str, participant: str = "",
                 stride_steps: int = 10, seed: int = 0, synthetic: bool = False):
        from neuroloop_nodes.data.features import WindowSet
        from neuroloop_nodes.data.labels import calibrate_threshold
        from neuroloop_nodes.sim.expert import action_deviations

        ws = WindowSet.concat(window_sets)
        pid = participant.zfill(3) if participant else (str(ws.participant[0]) if len(ws) else "")
        keep = (ws.participant == pid) & np.isfinite(ws.labels.get(granularity, np.full(len(ws), np.nan)))
        if not keep.any():
            raise ConfigError(f"parameter 'participant': no labelled windows of participant {pid!r} to draw from")
        self.pool, self.pid, self.granularity = ws.subset(keep), pid, granularity
        self.stride_steps, self.synthetic = stride_steps, synthetic
        self.rng = np.random.default_rng(seed)
        devs = [action_deviations(e.actions, e.obs[:-1], e.desired_goal) for e in demos] or [np.zeros(1)]
        alld = np.concatenate(devs)
        self.dev_range = (float(alld.min()), float(max(alld.max(), alld.min() + 1e-9)))
        failed = [d.sum() for d, e in zip(devs, demos) if not e.successes[-1]]
        self.threshold = calibrate_threshold(np.asarray(failed))

    def labels(self, ep: Episode) -> dict[str, np.ndarray]:
        """Per-step labels of an online episode's actions (binary, ternary, continuous)."""
        from neuroloop_nodes.data.labels import episode_labels
        from neuroloop_nodes.sim.expert import action_deviations

        dev = action_deviations(ep.actions, ep.obs[:-1], ep.desired_goal)
        labels = episode_labels(dev, bool(ep.successes[-1]), self.threshold)
        lo, hi = self.dev_range
        labels["continuous"] = np.clip((dev - lo) / (hi - lo), 0.0, 1.0)
        return labels

    def react(self, ep: Episode, first_index: int) -> list[WindowOut]:
        """The windows this participant sends about ``ep``, indexed from ``first_index``."""
        labels = self.labels(ep)
        steps = sorted(set(range(0, ep.n_steps, self.stride_steps)) | {ep.n_steps - 1})
        pool_y = self.pool.labels[self.granularity]
        out = []
        for t in steps:
            y = labels[self.granularity][t]
            if self.granularity == "continuous":
                cand = np.argsort(np.abs(pool_y - y))[:20]
            else:
                cand = np.flatnonzero(pool_y == y)
                if cand.size == 0:  # this participant never produced that label: nearest label instead
                    cand = np.flatnonzero(np.abs(pool_y - y) == np.abs(pool_y - y).min())
            i = int(self.rng.choice(cand))
            w = from_window_set(self.pool, i, first_index + len(out), "participant", episode_id=ep.episode_id,
                                step_index=t, participant=self.pid, synthetic=self.synthetic)
            # ground truth = the label of the action it reacts to, not of the recorded window's own context
            w.labels = {k: float(labels[k][t]) for k in ("binary", "ternary", "continuous")}
            out.append(w)
        return out
