"""The learning-curve section of the report page (report/page.py), drawn against the committed
reference curves (config/reference_curves.yaml, written by docs/results/live/reference_curves.py
from the committed study runs): the live study's feedback-off arm and the signal study's tuned
Baseline, both at ./nl up's learner settings on FetchPickAndPlace-v4. ``standing`` says in words
where a run stands between them."""

from __future__ import annotations

import base64
import io

import numpy as np
import yaml

from neuroloop_nodes.agent.cpu import cpu_name
from neuroloop_nodes.loopback import config_file

__all__ = ["wilson_interval", "learning_curve", "load_references", "standing", "draw", "agg_pyplot", "png_base64"]

ENV_ID = "FetchPickAndPlace-v4"
STYLES = {"feedback_off": ("tab:grey", "--"), "tuned_baseline": ("tab:purple", ":")}


def load_references(env_id: str | None, machine: str | None = None) -> dict:
    """The reference curves by kind, or {} where they do not apply (another task) or are not installed.

    A kind may be measured on several CPUs (``kind:`` in the file; the name where it has none):
    results compare within one CPU, so the curve whose ``machine`` is ``machine`` (the run's,
    agent.cpu.cpu_name()) is taken, else the kind's first curve."""
    if env_id not in (None, ENV_ID):
        return {}

    try:
        doc = yaml.safe_load(config_file("reference_curves.yaml").read_text())
    except FileNotFoundError:
        return {}
    out: dict = {}
    for name, ref in (doc.get("curves") or {}).items():
        kind = ref.get("kind", name)
        if kind not in out or (machine and ref.get("machine") == machine and out[kind].get("machine") != machine):
            out[kind] = ref
    return out


def _first_at(x: np.ndarray, p: np.ndarray, level: float) -> float | None:
    hit = np.flatnonzero(p >= level)
    return float(x[hit[0]]) if len(hit) else None


def standing(x: np.ndarray, p: np.ndarray, refs: dict) -> list[str]:
    """Lines comparing the run (evaluations at env steps ``x``, success ``p``) with each reference."""
    if not refs or not len(x):
        return []
    mine = _first_at(x, p, 0.9)
    out = []
    for ref in refs.values():
        rx, rp = np.asarray(ref["env_steps"], float), np.asarray(ref["median_success"], float)
        theirs = ref.get("median_first_eval_at_0.9")
        at = float(np.interp(x[-1], rx, rp))
        where = (f"this run reached 0.9 at {int(mine):,} env steps, {ref['label']} at a median {int(theirs):,} "
                 f"({'sooner' if mine < theirs else 'later' if mine > theirs else 'the same'} by {abs(int(mine - theirs)):,})"
                 if mine is not None and theirs else
                 f"at {int(x[-1]):,} env steps this run has {p[-1]:.2f}, {ref['label']} a median {at:.2f}")
        out.append(f"{where} ({ref['seeds']} seeds, {ref['machine']}; {ref['source']})")
    return out


def draw(ax, refs: dict) -> None:
    for name, ref in refs.items():
        colour, ls = STYLES.get(name, ("tab:brown", "-."))
        x = np.asarray(ref["env_steps"], float)
        ax.fill_between(x, ref["min_success"], ref["max_success"], color=colour, alpha=0.08, lw=0)
        ax.plot(x, ref["median_success"], color=colour, ls=ls, lw=1.2,
                label=f"{ref['label']}: median of {ref['seeds']} seeds (band: min-max)")


def wilson_interval(successes, n, z: float = 1.959964) -> tuple[np.ndarray, np.ndarray]:
    """95 % Wilson score interval of a binomial proportion (vectorised); n = 0 gives (0, 1)."""
    k, n = np.asarray(successes, float), np.asarray(n, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = np.where(n > 0, k / n, 0.0)
        denom = 1 + z * z / n
        centre = (p + z * z / (2 * n)) / denom
        half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    lo, hi = np.where(n > 0, centre - half, 0.0), np.where(n > 0, centre + half, 1.0)
    return np.clip(lo, 0, 1), np.clip(hi, 0, 1)


def png_base64(fig) -> str:
    # matplotlib only when a figure is drawn (a slow import)
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode()


def agg_pyplot():
    # matplotlib only when a figure is drawn (a slow import)
    import matplotlib

    matplotlib.use("Agg")
    # pyplot once the backend is chosen
    import matplotlib.pyplot as plt

    return plt


def learning_curve(data, references: bool = True, machine: str | None = None) -> tuple[str | None, list[str]]:
    """The run's curve (``data``: report.page.RunData), drawn against the committed reference curves (config/reference_curves.yaml) unless
    ``references`` is False; those of ``machine``'s CPU where there are (default: this machine's)."""
    df = data.evals
    if not len(df):
        return None, ["no evaluation yet"]
    refs = load_references(data.config.get("env_id"), machine or cpu_name()) if references else {}
    plt = agg_pyplot()
    n = df["eval_episodes"].to_numpy(float) if "eval_episodes" in df else np.full(len(df), 25.0)
    p = df["success_rate"].to_numpy(float)
    lo, hi = wilson_interval(np.round(p * n), n)
    x = df["env_steps"].to_numpy(float)
    fig, ax = plt.subplots(figsize=(7, 3.4))
    ax.fill_between(x, lo, hi, alpha=0.25, label="95 % Wilson interval")
    ax.plot(x, p, marker="o", lw=1.5, label="evaluation success")
    draw(ax, refs)
    if "injected_steps" in df and df["injected_steps"].max() > 0:
        ax.axvline(df.loc[df["injected_steps"] > 0, "env_steps"].min(), color="grey", ls=":", lw=1,
                   label="demonstrations injected")
    ax.set_xlabel("env steps (injected included)")
    ax.set_ylabel("success rate")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    last = len(df) - 1
    lines = [f"{len(df)} evaluations of {int(n[last])} deterministic episodes each; last at {int(x[last])} env steps: "
             f"success {p[last]:.2f} (95 % interval {lo[last]:.2f}-{hi[last]:.2f})"] + standing(x, p, refs)
    return png_base64(fig), lines
