"""Running mean/std normaliser (HER baselines style): float64 sums, clipped output."""

from __future__ import annotations

import numpy as np
import torch

__all__ = ["Normaliser"]


class Normaliser:
    """x -> clip((x - mean) / max(std, eps), -clip, clip), statistics over everything seen."""

    def __init__(self, size: int, eps: float = 0.01, clip: float = 5.0) -> None:
        self.size, self.eps, self.clip = int(size), float(eps), float(clip)
        self.sum = np.zeros(size, np.float64)
        self.sumsq = np.zeros(size, np.float64)
        self.count = 0
        self.mean = np.zeros(size, np.float32)
        self.std = np.ones(size, np.float32)
        self._t_mean = torch.zeros(size)
        self._t_std = torch.ones(size)

    def update(self, x: np.ndarray) -> None:
        x = np.asarray(x, np.float64).reshape(-1, self.size)
        self.sum += x.sum(axis=0)
        self.sumsq += np.square(x).sum(axis=0)
        self.count += x.shape[0]
        self._recompute()

    def _recompute(self) -> None:
        n = max(self.count, 1)
        mean = self.sum / n
        var = np.maximum(self.eps**2, self.sumsq / n - np.square(mean))
        self.mean = mean.astype(np.float32)
        self.std = np.sqrt(var).astype(np.float32)
        self._t_mean = torch.from_numpy(self.mean.copy())
        self._t_std = torch.from_numpy(self.std.copy())

    def __call__(self, x):
        if isinstance(x, torch.Tensor):
            return torch.clamp((x - self._t_mean) / self._t_std, -self.clip, self.clip)
        return np.clip((np.asarray(x, np.float32) - self.mean) / self.std, -self.clip, self.clip)

    def state_dict(self) -> dict:
        return {"sum": self.sum.copy(), "sumsq": self.sumsq.copy(), "count": self.count,
                "eps": self.eps, "clip": self.clip}

    def load_state_dict(self, d: dict) -> None:
        if np.shape(d["sum"]) != (self.size,):
            raise ValueError(f"normaliser state has size {np.shape(d['sum'])}, expected ({self.size},)")
        self.sum = np.array(d["sum"], np.float64)
        self.sumsq = np.array(d["sumsq"], np.float64)
        self.count = int(d["count"])
        self._recompute()
