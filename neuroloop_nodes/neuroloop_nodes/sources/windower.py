"""Cut a live sample stream into the same windows the offline code cuts from a whole session.

Offline (``data.features.make_windows``) resamples each contiguous segment of a session onto a
uniform grid anchored at the segment's first sample and cuts windows ending every ``hop`` grid
samples. Live, samples arrive in bursts; ``OnlineWindower`` keeps the raw samples it still needs
and emits a window as soon as a raw sample at or after its last grid point has arrived (linear
interpolation needs both neighbours), so its windows are the offline windows of the same samples.
A gap longer than ``max_gap_s`` ends the segment (counted in ``gaps``); no window spans it. So
does a sample with a NaN or inf channel (a device's bad sample; counted in ``bad_samples``), and a jump back by more than that (a restarted stream or device whose clock starts again);
samples that are late by less are dropped and counted.
Written by hand: no library cuts bursty irregular samples onto the training grid incrementally.
"""

from __future__ import annotations

import numpy as np

from neuroloop_nodes.data.features import DEFAULT_SPEC, FeatureSpec, compute_features
from neuroloop_nodes.sources.base import WindowOut


class OnlineWindower:
    def __init__(self, spec: FeatureSpec = DEFAULT_SPEC, hop: int = 5, max_gap_s: float = 2.0):
        if hop < 1:
            raise ValueError(f"hop must be >= 1 grid sample, got {hop}")
        self.spec, self.hop, self.max_gap_s = spec, int(hop), float(max_gap_s)
        self.rate = spec.sample_rate_hz
        self.gaps = 0
        self.bad_samples = 0
        self.dropped_out_of_order = 0
        self.segment = -1
        self._reset()

    def _reset(self) -> None:
        self.t0 = None  # the segment's first sample time: the grid's anchor
        self.times = np.zeros(0)
        self.values = np.zeros((0, len(self.spec.channels)))
        self.next_end = self.spec.window_samples - 1  # grid index of the next window's last sample

    def push(self, times, values) -> list[WindowOut]:
        """Add samples (times (M,) seconds, values (M, C)); return the windows they complete."""
        times = np.asarray(times, dtype=np.float64).reshape(-1)
        if len(times) == 0:  # an empty pull (found by tests/sources/test_windower_properties.py)
            return []
        values = np.asarray(values, dtype=np.float64).reshape(len(times), -1)
        if values.shape[1] != len(self.spec.channels):
            raise ValueError(f"samples have {values.shape[1]} channels, the feature spec has "
                             f"{len(self.spec.channels)} ({', '.join(self.spec.channels)})")
        out: list[WindowOut] = []
        finite = np.isfinite(values).all(axis=1)
        for t, v, ok in zip(times, values, finite):
            if not ok:  # a bad sample ends the segment: no window spans it
                self.bad_samples += 1
                if self.t0 is not None:
                    self.gaps += 1
                    self._reset()
                continue
            last = self.times[-1] if len(self.times) else (None if self.t0 is None else self.t0)
            if last is not None and last - self.max_gap_s <= t <= last:
                self.dropped_out_of_order += 1  # a late or repeated sample
                continue
            if last is not None and abs(t - last) > self.max_gap_s:  # a gap, or a restarted stream's clock
                self.gaps += 1
                self._reset()
            if self.t0 is None:
                self.t0 = t
                self.segment += 1
            self.times = np.append(self.times, t)
            self.values = np.vstack([self.values, v[None]])
            out += self._emit()
        return out

    def _emit(self) -> list[WindowOut]:
        out = []
        S = self.spec.window_samples
        while True:
            end_t = self.t0 + self.next_end / self.rate
            if self.times[-1] < end_t - 1e-12:
                break
            grid = self.t0 + (np.arange(self.next_end - S + 1, self.next_end + 1)) / self.rate
            win = np.column_stack([np.interp(grid, self.times, self.values[:, c]) for c in range(self.values.shape[1])])
            # index -1: the source that publishes it numbers it (lsl.LiveFeed, participant.CausalParticipant)
            out.append(WindowOut(-1, float(grid[-1]), win, compute_features(win[None], self.spec)[0], self.spec,
                                 "live", segment=self.segment))
            self.next_end += self.hop
            # keep the samples the next window needs: from the last one at or before its first grid point
            first = self.t0 + (self.next_end - S + 1) / self.rate
            keep = max(0, int(np.searchsorted(self.times, first, side="right")) - 1)
            self.times, self.values = self.times[keep:], self.values[keep:]
        return out
