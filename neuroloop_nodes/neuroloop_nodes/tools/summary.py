"""End-of-run summary of a learner run: learning-curve plot and a Markdown table."""

from __future__ import annotations

from pathlib import Path


def write_summary(run_dir: str | Path, rows: list[dict], info: dict) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    run_dir = Path(run_dir)
    df = pd.DataFrame(rows)
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=120)
    if len(df):
        ax.plot(df["env_steps"], df["success_rate"], marker="o", lw=1.5)
        if "injected_steps" in df and df["injected_steps"].max() > 0:
            first = df.loc[df["injected_steps"] > 0, "env_steps"].min()
            ax.axvline(first, color="grey", ls=":", lw=1, label="demonstrations injected")
            ax.legend(loc="lower right", fontsize=8)
    cfg = info.get("config", {})
    aug = cfg.get("augmentation", {})
    ax.set_title(f"{aug.get('condition', '?')} ({cfg.get('demos', {}).get('granularity', '?')}), "
                 f"seed {cfg.get('seed', '?')}", fontsize=10)
    ax.set_xlabel("env steps (injected included)")
    ax.set_ylabel("evaluation success rate")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(run_dir / "learning_curve.png")
    plt.close(fig)
    lines = [f"# NeuroLoop run `{run_dir.name}`", "",
             "![learning curve](learning_curve.png)", "",
             f"- condition: {aug.get('condition')}, labels: {aug.get('labels')}, "
             f"granularity: {cfg.get('demos', {}).get('granularity')}, "
             f"finetune threshold: {cfg.get('demos', {}).get('finetune_threshold')}",
             *(f"- {k}: {v}" for k, v in info.items() if k != "config"), "",
             "| env steps | injected | episodes | updates | success | return | wall s |",
             "| ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in rows:
        lines.append(f"| {r['env_steps']} | {r['injected_steps']} | {r['episodes']} | {r['updates']} | "
                     f"{r['success_rate']:.2f} | {r['mean_return']:.1f} | {r['wall_s']} |")
    path = run_dir / "summary.md"
    path.write_text("\n".join(lines) + "\n")
    return path
