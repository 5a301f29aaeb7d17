"""Every figure from constructed results (fast, no training)."""

import numpy as np
import pandas as pd

from neuroloop_nodes.experiments import stats
from neuroloop_nodes.experiments.figures import make_figures
from neuroloop_nodes.experiments.sweep import DEFAULT_FACTORS, SweepSpec


def test_all_figures_from_a_constructed_sweep(tmp_path):
    spec = SweepSpec.from_dict({"name": "f", "seeds": [0, 1], "base": {"total_steps": 1000, "eval": {"every_steps": 250}},
                                "studies": {"main": {"condition": ["none", "baseline", "q_augmentation"],
                                                     "granularity": ["binary", "ternary"], "task": ["passive", "pooled"]},
                                            "noise": {"condition": "q_augmentation", "noise_tau": [0.0, 0.2, 0.4]},
                                            "ft": {"condition": ["baseline", "q_augmentation"], "finetune_threshold": [0.0, 0.5]},
                                            "ctl": {"condition": "q_augmentation", "labels": ["decoded", "shuffled", "oracle"]}},
                                "noise_floor": {"condition": "baseline"}})
    rows = []
    for t in spec.trials():
        r = t.row()
        speed = 1.0 + (0.5 if r["condition"] == "q_augmentation" else 0) - (r["noise_tau"] or 0)
        for s in range(0, 1001, 250):
            rows.append({**r, "env_steps": s, "success_rate": min(1.0, speed * s / 1000 + 0.02 * t.base_seed)})
    res = pd.DataFrame(rows)
    summ = stats.seed_summaries(res)
    paths = make_figures(res, summ, dict(DEFAULT_FACTORS), tmp_path, "2 seeds")
    names = sorted(p.name for p in paths)
    assert names == ["controls.png", "curves_binary.png", "curves_ternary.png", "finetune_ablation.png",
                     "noise_ablation.png"]
    assert all(p.stat().st_size > 5000 for p in paths)
    comps = stats.paired_comparisons(summ, metrics=("auc",))
    q = comps[(comps["condition"] == "q_augmentation") & (comps["noise_tau"] == 0.0) & (comps["labels"] == "decoded")
              & (comps["finetune_threshold"] == 0.0)]
    assert len(q) == 4 and (q["diff"] > 0).all()  # 2 granularities x 2 tasks, all faster than Baseline
    assert np.isclose(stats.noise_floor(summ, metrics=("auc",))["diff"].iloc[0], 0.0)
