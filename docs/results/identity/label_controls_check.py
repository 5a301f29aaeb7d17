# Checks that the restructuring changed no output (docs/results/identity/README.md); not part of the suite.
# usage: label_controls_check.py OLD_DIR (the implementations before 0fdf4d1, as old_augmentation.py and
# old_online_controls.py)
import sys, pickle, dataclasses
from pathlib import Path
sys.path.insert(0, sys.argv[1])
import numpy as np
import old_augmentation as OA, old_online_controls as OO
from neuroloop_nodes.agent import augmentation as NA, online_controls as NO
from neuroloop_nodes.agent.config import AugmentationConfig
from neuroloop_nodes.types import Episode, Feedback, Granularity

def ep(i, T, rng):
    e = Episode.__new__(Episode)
    return e
# build real Episode via a helper from tests
sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tests" / "agent"))
from test_augmentation import _ep
n_checked = 0
for gran in ("binary", "ternary", "continuous"):
    for labels in ("decoded", "oracle", "shuffled", "inverted", "constant"):
        for centre in (False, True):
            for cond in ("q_augmentation", "all", "baseline", "reward"):
                cfg = AugmentationConfig(condition=cond, labels=labels, centre=centre)
                rng = np.random.default_rng(7)
                def make(k):
                    out = []
                    for j in range(k):
                        e = _ep()
                        T = e.n_steps
                        g = Granularity(gran)
                        if g is Granularity.CONTINUOUS:
                            err = rng.random(T).astype(np.float32); err[: rng.integers(0, 4)] = np.nan
                            fb = Feedback(g, np.full(T, -1, np.int64), rng.random(T).astype(np.float32), err)
                            e.labels["continuous"] = rng.random(T).astype(np.float32)
                        else:
                            c = rng.integers(-1, g.n_classes, T)
                            fb = Feedback(g, c.astype(np.int64), (0.5 + rng.random(T) / 2).astype(np.float32), None)
                            e.labels[gran] = rng.integers(0, g.n_classes, T)
                        out.append((e, fb))
                    return out
                demos = make(5); online = make(6)
                r1, r2 = np.random.default_rng(3), np.random.default_rng(3)
                pa = OA.prepare_demonstrations(demos, cfg, r1); pb = NA.prepare_demonstrations(demos, cfg, r2)
                oa, ob = OO.OnlineControls(), NO.OnlineControls()
                oa.observe([fb for _, fb in demos], pa); ob.observe([fb for _, fb in demos], pb)
                outs = []
                for e, fb in online:
                    qa = oa.prepare(e, fb, cfg, r1); qb = ob.prepare(e, fb, cfg, r2)
                    outs.append((qa, qb))
                for x, y in list(zip(pa, pb)) + outs:
                    assert x.bonus.tobytes() == y.bonus.tobytes() and x.bonus.dtype == y.bonus.dtype, (gran, labels, centre, cond)
                    assert x.mask.tobytes() == y.mask.tobytes()
                    cb = lambda v: None if v is None else np.asarray(v, np.float64).tobytes()
                    assert (not x.mask.any() and not y.mask.any()) or cb(x.centred_by) == cb(y.centred_by), (gran, labels, centre, cond, x.centred_by, y.centred_by)
                sa, sb = oa.state_dict(), ob.state_dict()
                assert all(sa[k].tobytes() == sb[k].tobytes() for k in sa)
                assert r1.bit_generator.state == r2.bit_generator.state, (gran, labels, centre, cond, "rng")
                n_checked += 1
print("identical:", n_checked, "combinations (demos, 6 online episodes, pool state, RNG state)")
