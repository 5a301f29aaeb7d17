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


def test_figures_plot_the_numbers_they_are_given(tmp_path, monkeypatch):
    """Not just files: what each figure draws, read back from the matplotlib objects."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kept = {}
    real_close = plt.close

    def keep(fig=None):
        kept[fig.axes[0].figure.get_suptitle() or fig.axes[0].get_title()] = fig

    monkeypatch.setattr(plt, "close", keep)
    spec = SweepSpec.from_dict({"name": "g", "seeds": [0, 1], "base": {"total_steps": 1000, "eval": {"every_steps": 250}},
                                "studies": {"main": {"condition": ["none", "baseline", "q_augmentation"],
                                                     "granularity": ["binary"], "task": ["passive"]},
                                            "noise": {"condition": "q_augmentation", "noise_tau": [0.0, 0.2, 0.4]},
                                            "ctl": {"condition": "q_augmentation", "labels": ["decoded", "shuffled"]}}})
    rows = []
    for t in spec.trials():
        r = t.row()
        speed = {"none": 0.5, "baseline": 1.0}.get(r["condition"], 2.0) - 2 * (r["noise_tau"] or 0)
        if r.get("labels") == "shuffled":
            speed = 1.0
        for s in range(0, 1001, 250):
            rows.append({**r, "env_steps": s, "success_rate": min(1.0, speed * s / 1000)})
    res = pd.DataFrame(rows)
    summ = stats.seed_summaries(res)
    make_figures(res, summ, dict(DEFAULT_FACTORS), tmp_path, "2 seeds")
    try:
        curves = next(f for k, f in kept.items() if k.startswith("Success rate, binary"))
        (ax,) = curves.axes
        lines = {ln.get_label(): ln for ln in ax.get_lines()}
        assert set(lines) == {"Pure online (n=2)", "Baseline (n=2)", "Q-Augmentation (n=2)"}
        x, base = lines["Baseline (n=2)"].get_data()
        x, base = np.asarray(x, float), np.asarray(base, float)
        np.testing.assert_allclose(base, np.minimum(1.0, x / 1000), atol=1e-9)  # the constructed curve itself
        _, q = lines["Q-Augmentation (n=2)"].get_data()
        np.testing.assert_allclose(np.asarray(q, float), np.minimum(1.0, 2 * x / 1000), atol=1e-9)
        assert ax.get_title() == "passive" and ax.get_ylim() == (-0.02, 1.02)

        noise = next(f for k, f in kept.items() if k.startswith("decoder noise tau ablation"))
        auc_ax = noise.axes[0]
        (container,) = [c for c in auc_ax.containers if hasattr(c, "lines")]
        xs, ys = container.lines[0].get_data()
        np.testing.assert_allclose(np.asarray(xs, float), [0.0, 0.2, 0.4])
        assert ys[0] > ys[1] > ys[2]  # noisier decoder, lower AUC, as constructed
        assert any(ln.get_label() == "Baseline passive" for ln in auc_ax.get_lines())

        ctl = next(f for k, f in kept.items() if k.startswith("Label controls"))
        (cax,) = ctl.axes
        heights = [p.get_height() for p in cax.patches]
        ticks = [t.get_text() for t in cax.get_xticklabels()]
        assert len(heights) == 2 and ["decoded" in ticks[0], "shuffled" in ticks[1]] == [True, True]
        assert heights[0] > heights[1]  # decoded labels beat shuffled ones in the constructed results
    finally:
        for f in kept.values():
            real_close(f)
