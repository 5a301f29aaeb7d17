"""The learner's end-of-run report: learning-curve plot and a Markdown summary (Session.write_summary)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import yaml

from neuroloop_nodes.agent.cpu import cpu_name
from neuroloop_nodes.defaults import GRANULARITY
from neuroloop_nodes.fileio import read_json_object
from neuroloop_nodes.loop.curves import load_references, standing
from neuroloop_nodes.loopback import config_file
from neuroloop_nodes.types import Granularity

V1_STEPS, V2_STEPS = 16200, 25950  # injected steps of generator v1's and v2's default passive sets


def _committed_baselines() -> dict:
    """The committed Baseline curves by (schedule.every, injected steps): config/baseline_curves.yaml
    (results as data, not code); {} where the file is not installed."""
    try:
        doc = yaml.safe_load(config_file("baseline_curves.yaml").read_text())
    except FileNotFoundError:
        return {}
    return {(int(c["schedule_every"]), int(c["injected_steps"])):
            dict(label=c["label"], first_0_5=c["first_0_5"], curve=tuple(zip(c["env_steps"], c["success"])))
            for c in doc["curves"]}


COMMITTED_BASELINES = _committed_baselines()


def committed_baseline(schedule_every: int, injected_steps: int) -> dict | None:
    return COMMITTED_BASELINES.get((int(schedule_every), int(injected_steps)))


def baseline_comparison(rows: list[dict], schedule_every: int = 20) -> str:
    """One line: this run's last evaluation against the committed Baseline of its schedule and data at the
    same env steps."""

    if not rows:
        return "- no evaluation yet, nothing to compare with the committed Baseline"
    last = rows[-1]
    injected = int(max(r.get("injected_steps", 0) for r in rows))
    ref = committed_baseline(schedule_every, injected)
    if ref is None:
        have = ", ".join(f"every {e} on {n:,} injected steps" for e, n in sorted(COMMITTED_BASELINES))
        return (f"- no committed Baseline for 10 gradient steps every {schedule_every} episodes with {injected:,} "
                f"injected demonstration steps (committed: {have}); this run ends at "
                f"{int(last['env_steps'])} env steps with {last['success_rate']:.2f}")
    steps, succ = np.array(ref["curve"], float).T
    at = float(last["env_steps"])
    if at > steps[-1]:
        return (f"- committed Baseline curve ({ref['label']}) ends at {int(steps[-1])} env steps (success "
                f"{succ[-1]:.2f}); this run is at {int(at)} with {last['success_rate']:.2f}")
    base = float(np.interp(at, steps, succ))
    return (f"- vs the committed Baseline (synthetic passive, {ref['label']}): {last['success_rate']:.2f} "
            f"here at {int(at)} env steps, Baseline {base:.2f} there (it first reaches 0.5 {ref['first_0_5']})")


def comparison_lines(rows: list[dict], cfg: dict, machine: str | None = None) -> list[str]:
    """Where the run stands: against the committed reference curves at ./nl up's schedule (10 gradient
    steps every 4 episodes on the default data: loop/curves.py; those of ``machine``'s CPU where
    there are, default this machine's), else the committed Baseline of its schedule and data."""

    every = int(cfg.get("schedule", {}).get("every", 20))
    injected = int(max((r.get("injected_steps", 0) for r in rows), default=0))
    refs = load_references(cfg.get("env_id"), machine or cpu_name()) if (every, injected) == (4, V2_STEPS) else {}
    if not refs or not rows:
        return [baseline_comparison(rows, every)]
    x = np.array([float(r["env_steps"]) for r in rows])
    p = np.array([float(r["success_rate"]) for r in rows])
    return [f"- {line}" for line in standing(x, p, refs)]


def write_summary(run_dir: str | Path, rows: list[dict], info: dict, decoded: list | None = None,
                  granularity: str = GRANULARITY) -> Path:
    """decoded: (window source, true label, (class, confidence, error)) per window with feedback."""
    # matplotlib only when a figure is drawn (a slow import)
    import matplotlib

    matplotlib.use("Agg")
    # pyplot once the backend is chosen
    import matplotlib.pyplot as plt
    # pandas only where a table is read or written
    import pandas as pd

    run_dir = Path(run_dir)
    df = pd.DataFrame(rows)

    decoded = decoded or []
    panels = 2 if decoded else 1
    fig, axes = plt.subplots(1, panels, figsize=(6 + 3.6 * (panels - 1), 3.5), dpi=120,
                             gridspec_kw={"width_ratios": [1.7, 1][:panels]})
    ax = axes[0] if panels > 1 else axes
    if len(df):
        ax.plot(df["env_steps"], df["success_rate"], marker="o", lw=1.5, label="this run")
        if "injected_steps" in df and df["injected_steps"].max() > 0:
            first = df.loc[df["injected_steps"] > 0, "env_steps"].min()
            ax.axvline(first, color="grey", ls=":", lw=1, label="demonstrations injected")
    cfg = info.get("config", {})
    aug = cfg.get("augmentation", {})
    ref = committed_baseline(int(cfg.get("schedule", {}).get("every", 20)),
                             int(df["injected_steps"].max()) if len(df) and "injected_steps" in df else 0)
    if ref is not None and len(df):  # the committed Baseline of this schedule, over this run's span
        steps, succ = np.array([p for p in ref["curve"] if p[0] <= max(df["env_steps"].max(), 1)], float).T
        ax.plot(steps, succ, ls="--", color="grey", lw=1.2, label=f"committed Baseline ({ref['label']})")
    if len(df):
        ax.legend(loc="upper left", fontsize=7)
    ax.set_title(f"{aug.get('condition', '?')} ({cfg.get('demos', {}).get('granularity', '?')}), "
                 f"seed {cfg.get('seed', '?')}", fontsize=10)
    ax.set_xlabel("env steps (injected included)")
    ax.set_ylabel("evaluation success rate")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    signal_lines = []
    if decoded:
        ax2 = axes[1]
        if granularity == Granularity.CONTINUOUS:
            y = np.array([d[1] for d in decoded])
            e = np.array([d[2][2] for d in decoded])
            ax2.scatter(y, e, s=4, alpha=0.4)
            ax2.set_xlabel("true action error")
            ax2.set_ylabel("decoded error estimate")
            r = float(np.corrcoef(y, e)[0, 1]) if len(y) > 2 and np.std(y) > 0 and np.std(e) > 0 else float("nan")
            signal_lines.append(f"- decoded vs true error: Pearson r {r:.2f} over {len(y)} windows (recorded windows and "
                                "the participant's pooled, each by its own decoder under the routed default; "
                                "by source: the report page)")
        else:
            k = Granularity(granularity).n_classes
            cm = np.zeros((k, k), int)
            for _, yt, (c, _, _) in decoded:
                if 0 <= int(yt) < k and 0 <= c < k:
                    cm[int(yt), c] += 1
            ax2.imshow(cm, cmap="Blues")
            for i in range(k):
                for j in range(k):
                    ax2.text(j, i, str(cm[i, j]), ha="center", va="center", fontsize=8)
            ax2.set_xticks(range(k))
            ax2.set_yticks(range(k))
            ax2.set_xlabel("decoded class")
            ax2.set_ylabel("true class")
            for src, name in ((0, "recorded windows"), (1, "simulated participant")):
                sel = [(int(yt), c) for s_, yt, (c, _, _) in decoded if s_ == src]
                if sel:
                    yt_, yp_ = np.array(sel).T
                    acc = np.mean(yt_ == yp_)
                    # balanced accuracy: online class priors differ from the dataset's (mostly "not optimal")
                    present = [c for c in range(k) if (yt_ == c).any()]
                    bal = np.mean([np.mean(yp_[yt_ == c] == c) for c in present])
                    signal_lines.append(f"- decoded vs true {granularity} label, {name}: accuracy {acc:.2f}, "
                                        f"balanced accuracy {bal:.2f} over {len(sel)} windows "
                                        f"(chance {1 / k:.2f}; {len(present)} true classes present)")
        ax2.set_title("neural feedback vs ground truth", fontsize=10)
    fig.tight_layout()
    fig.savefig(run_dir / "learning_curve.png")
    plt.close(fig)
    machine = info.get("machine") or cpu_name()  # results compare within one CPU: say which
    if decoded and aug.get("condition") in ("baseline", "none"):  # the default since issue 36
        signal_lines.append("- neural feedback: decoded and shown (above; the report page), not applied: with its "
                            "mean matched to its controls' it has not been shown to help the robot learn "
                            "(docs/results/signal/matched/README.md)")
    applied = read_json_object(Path(run_dir) / "applied.json")
    if applied and applied.get("online_labels") not in (None, "none"):  # what the learner applied, with its sign
        signal_lines.append(f"- applied online bonus ({applied['online_labels']}, centring {applied.get('centring')}): "
                            f"mean {applied['online_mean_bonus']:+.3f}, SD {applied['online_bonus_sd']:.3f} over "
                            f"{applied['online_bonus_entries']} entries")
    lines = [f"# NeuroLoop run `{run_dir.name}`", "",
             "![learning curve](learning_curve.png)", "",
             f"- condition: {aug.get('condition')}, labels: {aug.get('labels')}, "
             f"granularity: {cfg.get('demos', {}).get('granularity')}, "
             f"finetune threshold: {cfg.get('demos', {}).get('finetune_threshold')}",
             *(f"- {k}: {v}" for k, v in info.items() if k != "config"),
             *([] if "machine" in info else [f"- machine: {machine}"]), *signal_lines,
             *comparison_lines(rows, cfg, machine), "",
             "| env steps | injected | episodes | updates | success | return | wall s |",
             "| ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in rows:
        lines.append(f"| {r['env_steps']} | {r['injected_steps']} | {r['episodes']} | {r['updates']} | "
                     f"{r['success_rate']:.2f} | {r['mean_return']:.1f} | {r['wall_s']} |")
    path = run_dir / "summary.md"
    path.write_text("\n".join(lines) + "\n")
    return path


class FeedbackLog:
    """``feedback_applied.csv`` (every feedback applied to a step) and ``feedback_received.csv``
    (window index, receive time in ns of the system clock) in a run directory; appends on resume."""

    APPLIED = ["source", "episode_id", "step", "window_index", "predicted_class", "confidence", "error_estimate"]

    def __init__(self, run_dir: str | Path) -> None:
        run_dir = Path(run_dir)
        self._files = [(run_dir / "feedback_applied.csv").open("a", newline=""),
                       (run_dir / "feedback_received.csv").open("a", newline="")]
        self._applied, self._received = (csv.writer(f) for f in self._files)
        if self._files[0].tell() == 0:
            self._applied.writerow(self.APPLIED)

    def applied(self, source: str, episode_id: int, step: int, window: int, d) -> None:
        """A FeedbackMatcher ``on_applied`` hook."""
        self._applied.writerow([source, episode_id, step, window, d.predicted_class, f"{d.confidence:.6g}",
                                f"{d.error_estimate:.6g}"])

    def received(self, window: int, time_ns: int) -> None:
        self._received.writerow([int(window), int(time_ns)])

    def close(self) -> None:
        for f in self._files:
            f.close()
