"""Success curves of the long runs: runs/learner/long_*/results.csv -> success_curves.csv + .png here."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

HERE = Path(__file__).resolve().parent
RUNS = HERE.parents[2] / "runs" / "learner"
LABEL = {"baseline": "Baseline (demos, no signal)", "q_augmentation": "Q-Augmentation (continuous)"}
COLOR = {"baseline": "tab:blue", "q_augmentation": "tab:orange"}

frames = [pd.read_csv(p) for p in sorted(RUNS.glob("long_*/results.csv"))]
df = pd.concat(frames, ignore_index=True).sort_values(["condition", "seed", "env_steps"])
cols = ["condition", "granularity", "seed", "env_steps", "online_steps", "injected_steps", "updates",
        "success_rate", "mean_return", "wall_s"]
df[cols].to_csv(HERE / "success_curves.csv", index=False)
fig, ax = plt.subplots(figsize=(7.5, 4.2))
for (cond, seed), g in df.groupby(["condition", "seed"]):
    ax.plot(g.env_steps / 1e3, g.success_rate, color=COLOR.get(cond), alpha=0.35, lw=1)
for cond, g in df.groupby("condition"):
    m = g.groupby("env_steps").success_rate.mean()
    n = g.seed.nunique()
    ax.plot(m.index / 1e3, m.values, color=COLOR.get(cond), lw=2, label=f"{LABEL.get(cond, cond)}, mean of {n} seed(s)")
ax.set_xlabel("env steps (thousands, 16.2k injected included)")
ax.set_ylabel("eval success (25 episodes)")
ax.set_title("FetchPickAndPlace-v4, synthetic passive data, paper schedule")
ax.set_ylim(-0.02, 1.02)
ax.grid(alpha=0.3)
ax.legend(loc="upper left")
fig.tight_layout()
fig.savefig(HERE / "success_curves.png", dpi=110)
print(df.groupby(["condition", "seed"]).success_rate.agg(["max", "last"]))
