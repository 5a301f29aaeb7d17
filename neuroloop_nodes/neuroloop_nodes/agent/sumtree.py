"""The prioritised replay's sum tree and the compiled kernels it and the HER buffer share
(agent/replay.py: the sampling rule)."""

from __future__ import annotations

import numpy as np

from neuroloop_nodes.jit import njit

__all__ = ["SumTree", "compiled_kernels"]


_KERNELS: list = []


def compiled_kernels():
    """(find, update, draw, td_priorities) compiled by numba, or None where numba is missing (the numpy
    code then runs, and the tests hold the two to the same batches and trees bit for bit).

    Why numba: the tree walk is 20 dependent steps per sample and a batch is ~40 small numpy calls of
    5-10 us dispatch each; compiled, one PER sample + update of 256 from a full 1M buffer is 0.62 ms
    against the numpy code's 2.69 ms on our 2-core Xeon (benchmarks/bench_learner.py prints both).
    cpprb's C++ buffer measured 0.47 ms for the tree alone and owns the storage, which HER
    relabelling needs to own.
    """
    if not _KERNELS:
        jit = njit()
        if jit is None:
            _KERNELS.append(None)
            return None

        @jit
        def find(tree, size, depth, values):
            # Level by level over the batch, branch-free: the loads of one level are independent, so the
            # CPU overlaps their cache misses (the lower levels of a 1M-leaf tree are out of cache);
            # sample by sample they form one chain of 20 dependent misses. 2x faster at 256 x 1M here.
            n = values.shape[0]
            v = values.copy()
            node = np.ones(n, np.int64)
            for _ in range(depth):
                for k in range(n):
                    left = 2 * node[k]
                    lv = tree[left]
                    right = (v[k] >= lv) & (tree[left + 1] > 0)  # never into a subtree without mass
                    v[k] -= lv * right
                    node[k] = left + right
            return node - size

        @jit
        def update(tree, size, idx, values):
            for k in range(idx.shape[0]):  # in order: for a repeated index the last value wins
                pos = idx[k] + size
                tree[pos] = values[k]
                pos >>= 1
                while pos >= 1:
                    tree[pos] = tree[2 * pos] + tree[2 * pos + 1]
                    pos >>= 1

        @jit
        def gather(obs, ag, goal, actions, bonus, mask, length, leaves, T, u_relabel, u_future, future_p):
            # One pass over the batch instead of ~12 fancy-indexing calls (each a full numpy dispatch and
            # its own walk over the scattered rows): same draws, same float arithmetic as the numpy code.
            B, D, G, A = leaves.shape[0], obs.shape[2], ag.shape[2], actions.shape[2]
            o = np.empty((B, D), np.float32)
            o2 = np.empty((B, D), np.float32)
            ag2 = np.empty((B, G), np.float32)
            g = np.empty((B, G), np.float32)
            a = np.empty((B, A), np.float32)
            b_r = np.empty(B, np.float32)
            b_q = np.empty(B, np.float32)
            m_r = np.empty(B, np.bool_)
            m_q = np.empty(B, np.bool_)
            rel = np.empty(B, np.bool_)
            for k in range(B):
                s, t = leaves[k] // T, leaves[k] % T
                for j in range(D):  # element loops: 1.4x faster than row-view copies here
                    o[k, j] = obs[s, t, j]
                for j in range(D):
                    o2[k, j] = obs[s, t + 1, j]
                for j in range(G):
                    ag2[k, j] = ag[s, t + 1, j]
                for j in range(A):
                    a[k, j] = actions[s, t, j]
                rel[k] = u_relabel[k] < future_p
                if rel[k]:
                    f = t + 1 + np.int64(np.floor(u_future[k] * (length[s] - t)))
                    for j in range(G):
                        g[k, j] = ag[s, f, j]
                else:
                    for j in range(G):
                        g[k, j] = goal[s, j]
                b_r[k], b_q[k] = bonus[s, t, 0], bonus[s, t, 2]
                m_r[k], m_q[k] = mask[s, t, 0], mask[s, t, 2]
            return o, o2, ag2, g, a, b_r, b_q, m_r, m_q, rel

        @jit
        def draw(tree, size, depth, u_strat, obs, ag, goal, actions, bonus, mask, length, T, u_relabel, u_future,
                 future_p):
            # SumTree.sample's stratified values and walk, then the batch: one call, not ~40 numpy calls
            # (each 5-10 us of dispatch on a 2 GHz core, most of the PER cost at batch 256).
            total = tree[1]
            seg, cap = total / u_strat.shape[0], np.nextafter(total, 0.0)
            values = np.empty(u_strat.shape[0], np.float64)
            for k in range(u_strat.shape[0]):
                values[k] = min((np.float64(k) + u_strat[k]) * seg, cap)
            leaves = find(tree, size, depth, values)
            p_leaf = np.empty(leaves.shape[0], np.float64)
            for k in range(leaves.shape[0]):
                p_leaf[k] = tree[leaves[k] + size]
            return (leaves, p_leaf) + gather(obs, ag, goal, actions, bonus, mask, length, leaves, T, u_relabel,
                                             u_future, future_p)

        @jit
        def td_priorities(td_abs, leaves, T, bonus, mask, eps, beta, floor):
            # base |delta| + eps, then augment_priority, as the numpy code; NaN max = refuse. The ** alpha
            # stays in numpy: LLVM's pow differs from numpy's in the last bit.
            n = leaves.shape[0]
            out = np.empty(n, np.float64)
            top = 0.0
            for k in range(n):
                base = abs(td_abs[k]) + eps
                if not np.isfinite(base):
                    return out, np.nan
                top = max(top, base)
                s, t = leaves[k] // T, leaves[k] % T
                p = (base + np.float64(bonus[s, t, 1])) * beta if mask[s, t, 1] else base
                out[k] = max(p, floor)
            return out, top

        _KERNELS.append((find, update, draw, td_priorities))
    return _KERNELS[0]


class SumTree:
    """Binary sum tree over ``capacity`` leaves in one float64 array (root at 1)."""

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"SumTree capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self.size = 1 << max(1, (self.capacity - 1).bit_length())
        self.depth = self.size.bit_length() - 1
        self.tree = np.zeros(2 * self.size, np.float64)

    @property
    def total(self) -> float:
        return float(self.tree[1])

    def get(self, idx: np.ndarray) -> np.ndarray:
        return self.tree[np.asarray(idx) + self.size]

    def update(self, idx: np.ndarray, values: np.ndarray) -> None:
        """Set leaves idx to values (for repeated indices the last one wins)."""
        idx = np.asarray(idx, dtype=np.int64).ravel()
        values = np.broadcast_to(np.asarray(values, dtype=np.float64), idx.shape)
        if idx.size == 0:
            return
        if np.any(values < 0) or not np.all(np.isfinite(values)):
            raise ValueError("SumTree priorities must be finite and >= 0")
        if idx.min() < 0 or idx.max() >= self.capacity:
            raise IndexError(f"SumTree leaf index out of range [0, {self.capacity})")
        kernels = compiled_kernels()
        if kernels is not None:
            kernels[1](self.tree, self.size, idx, values.astype(np.float64, copy=False))
            return
        # keep the last occurrence of each index
        rev_unique, rev_first = np.unique(idx[::-1], return_index=True)
        last = idx.size - 1 - rev_first
        pos = rev_unique + self.size
        self.tree[pos] = values[last]
        pos = np.unique(pos >> 1)
        for _ in range(self.depth):
            self.tree[pos] = self.tree[2 * pos] + self.tree[2 * pos + 1]
            pos = np.unique(pos >> 1)

    def find(self, values: np.ndarray) -> np.ndarray:
        """Leaf indices whose cumulative-sum interval contains each value.

        Never returns a zero-priority leaf while the total is positive: the
        descent only enters subtrees with positive mass.
        """
        values = np.array(values, dtype=np.float64)
        kernels = compiled_kernels()
        if kernels is not None and values.ndim == 1:
            return kernels[0](self.tree, self.size, self.depth, values)
        node = np.ones(values.shape, np.int64)
        tree = self.tree
        for _ in range(self.depth):
            left = 2 * node
            lv = tree[left]
            right_mass = tree[left + 1]
            go_right = (values >= lv) & (right_mass > 0)
            values = np.where(go_right, values - lv, values)
            node = left + go_right
        return node - self.size

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """n leaves, stratified: one uniform draw in each of n equal segments."""
        total = self.total
        if total <= 0:
            raise ValueError("cannot sample from an empty SumTree")
        seg = total / n
        values = (np.arange(n) + rng.random(n)) * seg
        return self.find(np.minimum(values, np.nextafter(total, 0)))
