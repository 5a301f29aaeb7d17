"""One self-contained HTML page per run: ``./nl report RUN_DIR`` (and the end of ``./nl up``).

What it reads: the run directory the learner wrote (``eval.csv`` or
``results.csv``, ``config.yaml``, ``feedback_applied.csv``,
``feedback_received.csv``, ``checkpoint.pt``) and the run's bag (found from
``params.yaml``'s recorder ``output_dir``, or given): ``/fnirs/windows``,
``/neural_feedback``, ``/learner_status``, ``/episodes``, read with rosbags
from the definitions embedded in the bag (no ROS needed).

What it shows, every image inlined as base64 (the page needs no network):

- the learning curve with each evaluation's 95 % Wilson interval (binomial:
  ``eval_episodes`` episodes per evaluation), against the committed feedback-off and
  tuned-Baseline curves (loop/references.py), and where the run stands between them;
- the feedback timeline: when each window's feedback arrived, decoded class
  against the true label, and the running agreement;
- the confusion matrix with balanced accuracy, per window source (recorded
  windows, simulated participant);
- the distribution of the augmentation applied: per transition that got
  feedback, the decoded bonus ``beta_X * c * mu_X[y]`` of each quantity the
  condition augments (docs/design.md 4), before any control or centring, and
  beside it the bonus the learner applied to online steps (``applied.json``,
  with its sign and the centring rule) and to the demonstrations
  (``injection.json``);
- throughput and latency: env steps per second over the run, decode latency,
  window -> feedback and window -> learner latency (p50 / p99);
- an animated GIF of the final policy's first evaluation episodes, rendered
  offscreen with MuJoCo (``report/video.py``).

Each section says plainly when its input is missing (no bag, no checkpoint).
"""

from __future__ import annotations

import argparse
import base64
import html
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from neuroloop_nodes.agent.augmentation import classifier_bonus, regressor_bonus
from neuroloop_nodes.agent.config import AugmentationConfig
from neuroloop_nodes.configbase import ConfigError, add_config_options, config_from_options, load_yaml_mapping
from neuroloop_nodes.fileio import read_json_object
from neuroloop_nodes.loop.curves import agg_pyplot, png_base64, learning_curve, wilson_interval
from neuroloop_nodes.report.video import VideoConfig, VideoError, render_run_video
from neuroloop_nodes.types import Granularity

__all__ = ["wilson_interval", "balanced_accuracy", "find_bag", "load_run", "write_report", "main"]

SOURCE_NAMES = {0: "recorded windows", 1: "simulated participant"}
CONDITION_QUANTITIES = {"none": (), "baseline": (), "prioritization": ("priority",), "reward": ("reward",),
                        "q_augmentation": ("q",), "all": ("reward", "priority", "q"),
                        "bc": ("q",), "advantage_bc": ("q",), "label_model": ("q",)}  # bc's cloning weight and the
# label model's targets sit in the q column


def balanced_accuracy(y_true, y_pred) -> float:
    """Mean per-class recall over the classes present in y_true (NaN if none)."""
    y_true, y_pred = np.asarray(y_true), np.asarray(y_pred)
    present = np.unique(y_true)
    if present.size == 0:
        return float("nan")
    return float(np.mean([np.mean(y_pred[y_true == c] == c) for c in present]))


@dataclass
class RunData:
    run_dir: Path
    bag: Path | None
    evals: "object"  # pandas DataFrame (may be empty)
    config: dict
    windows: dict = field(default_factory=dict)  # window_index -> (source, log_ns, publish_ns, truth)
    feedback: dict = field(default_factory=dict)  # window_index -> (log_ns, class, confidence, error, latency_ms)
    status: list = field(default_factory=list)  # (log_ns, env_steps + injected_steps, env_steps_per_second)
    episodes: list = field(default_factory=list)  # log_ns of each online episode
    granularity: str = "binary"
    notes: list = field(default_factory=list)


def find_bag(run_dir: Path) -> Path | None:
    """The bag the run's recorder wrote, from params.yaml (paths relative to where ./nl up ran)."""

    params = run_dir / "params.yaml"
    if not params.is_file():
        return None
    try:
        out = yaml.safe_load(params.read_text())["recorder"]["ros__parameters"]["output_dir"]
    except (KeyError, TypeError, yaml.YAMLError):
        return None
    p = Path(out)
    for cand in ([p] if p.is_absolute() else [Path.cwd() / p, run_dir.parent.parent / p, run_dir.parent / p]):
        if cand.is_dir() and any(cand.glob("*.mcap")):
            return cand
    return None


class NotARunError(ValueError):
    """The directory is not a run's, or a file in it is not what a run writes; the message names it."""


def load_run(run_dir: str | Path, bag: str | Path | None = None) -> RunData:
    # pandas only where a table is read or written
    import pandas as pd

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise FileNotFoundError(f"no run directory at {run_dir}")
    res = next((run_dir / f for f in ("eval.csv", "results.csv") if (run_dir / f).is_file()), None)
    cfg_path = run_dir / "config.yaml"
    if res is None and not cfg_path.is_file() and bag is None:
        raise NotARunError(f"{run_dir}: not a run directory (no eval.csv, results.csv or config.yaml; a run "
                           f"directory is what ./nl up or ./nl learn train writes, e.g. runs/loop_<stamp>)")
    try:
        evals = pd.read_csv(res) if res else pd.DataFrame()
    except (ValueError, UnicodeDecodeError) as exc:  # pandas' ParserError and EmptyDataError are ValueErrors
        raise NotARunError(f"{res}: not a readable evaluation table ({str(exc).splitlines()[0]})") from None
    try:
        config = load_yaml_mapping(cfg_path, "run configuration") if cfg_path.is_file() else {}
    except ConfigError as exc:
        raise NotARunError(str(exc)) from None
    bag = Path(bag) if bag else find_bag(run_dir)
    data = RunData(run_dir, bag, evals, config or {})
    data.granularity = (config or {}).get("demos", {}).get("granularity", "binary")
    if res is None:
        data.notes.append(f"no eval.csv or results.csv in {run_dir}")
    if bag is None:
        data.notes.append("no bag found (params.yaml names none, or it is gone): the timeline, confusion matrix "
                          "and latency sections are empty; give it with --bag")
    else:
        _read_bag(data, bag)
    return data


def _read_bag(data: RunData, bag: Path) -> None:
    """Raw messages and their times from our streaming reader (cut-off bags too), decoded by rosbags
    from the definitions embedded in the bag."""
    # rosbags only to read a bag's embedded message definitions
    from rosbags.highlevel import AnyReader

    # lazy: recording.reader loads mcap; importing this module does not
    from neuroloop_nodes.recording.reader import BagReader

    label = {"binary": "binary_label", "ternary": "ternary_label", "continuous": "continuous_label"}[data.granularity]
    topics = ("/fnirs/windows", "/neural_feedback", "/learner_status", "/episodes")
    with AnyReader([bag]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for bm in BagReader(bag).messages(topics=[t for t in topics if t in types]):
            m = reader.deserialize(bm.data, types[bm.topic])
            if bm.topic == "/fnirs/windows":
                truth = getattr(m, label) if m.labels_known else None
                data.windows[int(m.window_index)] = (int(m.source), bm.log_time_ns, bm.publish_time_ns, truth)
            elif bm.topic == "/neural_feedback":
                data.feedback[int(m.window_index)] = (bm.log_time_ns, int(m.predicted_class), float(m.confidence),
                                                      float(m.error_estimate), float(m.decode_latency_ms))
            elif bm.topic == "/learner_status":
                data.status.append((bm.log_time_ns, int(m.env_steps) + int(m.injected_steps),
                                    float(m.env_steps_per_second)))
            elif bm.topic == "/episodes":
                data.episodes.append(bm.log_time_ns)


# -- figures ----------------------------------------------------------------------------------------
def _joined(data: RunData):
    """(window index, source, arrival s, truth, class, confidence, error) of every decoded window with a truth."""
    if not data.windows:
        return None
    t0 = min(v[1] for v in data.windows.values())
    rows = []
    for w, (src, _, _, truth) in data.windows.items():
        fb = data.feedback.get(w)
        if fb is None or truth is None:
            continue
        rows.append((w, src, (fb[0] - t0) / 1e9, float(truth), fb[1], fb[2], fb[3]))
    return np.array(rows, float) if rows else None


def feedback_timeline(data: RunData) -> tuple[str | None, list[str]]:
    j = _joined(data)
    if j is None:
        return None, ["no decoded window with a known label in the bag"]
    plt = agg_pyplot()
    j = j[np.argsort(j[:, 2])]
    t, truth, cls, src = j[:, 2], j[:, 3], j[:, 4], j[:, 1]
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7, 4.2), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    rng = np.random.default_rng(0)
    if data.granularity == Granularity.CONTINUOUS:
        ax.scatter(t, j[:, 6], s=2, alpha=0.3, label="decoded error estimate")
        ax.scatter(t, truth, s=2, alpha=0.3, label="true action error")
        ax.set_ylabel("error")
        agree = 1 - np.abs(j[:, 6] - truth)
        ax2.set_ylabel("1 - |error|")
    else:
        ok = cls == truth
        jit = rng.uniform(-0.3, 0.3, len(t))
        ax.scatter(t[ok], cls[ok] + jit[ok], s=2, alpha=0.3, color="tab:green", label="decoded = true")
        ax.scatter(t[~ok], cls[~ok] + jit[~ok], s=2, alpha=0.3, color="tab:red", label="decoded != true")
        k = Granularity(data.granularity).n_classes
        ax.set_yticks(range(k))
        ax.set_ylabel("decoded class")
        agree = ok.astype(float)
        ax2.set_ylabel("agreement")
    ax.legend(loc="upper right", fontsize=7, markerscale=4)
    for s, name in SOURCE_NAMES.items():
        sel = src == s
        if sel.sum() >= 2:
            win = max(1, min(200, int(sel.sum()) // 5))
            run = np.convolve(agree[sel], np.ones(win) / win, mode="valid")  # mean of the last `win` windows
            ax2.plot(t[sel][win - 1:], run, lw=1, label=f"{name} (last {win} windows)")
    ax2.set_ylim(0, 1.02)
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7, loc="lower right")
    ax2.set_xlabel("feedback arrival (s since the first window)")
    fig.tight_layout()
    per = ", ".join(f"{int((src == s).sum())} {n}" for s, n in SOURCE_NAMES.items())
    return png_base64(fig), [f"{len(j)} decoded windows with a known label ({per}) over {t.max() - t.min():.0f} s"]


def confusion(data: RunData) -> tuple[str | None, list[str]]:
    j = _joined(data)
    if j is None:
        return None, ["no decoded window with a known label in the bag"]
    plt = agg_pyplot()
    sources = [s for s in SOURCE_NAMES if (j[:, 1] == s).any()]
    fig, axes = plt.subplots(1, len(sources), figsize=(3.4 * len(sources), 3.2), squeeze=False)
    lines = []
    for ax, s in zip(axes[0], sources):
        sel = j[j[:, 1] == s]
        if data.granularity == Granularity.CONTINUOUS:
            ax.scatter(sel[:, 3], sel[:, 6], s=3, alpha=0.3)
            ok = np.std(sel[:, 3]) > 0 and np.std(sel[:, 6]) > 0 and len(sel) > 2
            r = float(np.corrcoef(sel[:, 3], sel[:, 6])[0, 1]) if ok else float("nan")
            ax.set_xlabel("true action error")
            ax.set_ylabel("decoded error estimate")
            ax.set_title(f"{SOURCE_NAMES[s]}: r = {r:.2f}", fontsize=9)
            lines.append(f"{SOURCE_NAMES[s]}: Pearson r {r:.2f} over {len(sel)} windows")
            continue
        k = Granularity(data.granularity).n_classes
        yt, yp = sel[:, 3].astype(int), sel[:, 4].astype(int)
        cm = np.zeros((k, k), int)
        for a, b in zip(yt, yp):
            if 0 <= a < k and 0 <= b < k:
                cm[a, b] += 1
        ax.imshow(cm, cmap="Blues")
        for a in range(k):
            for b in range(k):
                ax.text(b, a, str(cm[a, b]), ha="center", va="center", fontsize=9,
                        color="white" if cm[a, b] > cm.max() / 2 else "black")
        ax.set_xticks(range(k))
        ax.set_yticks(range(k))
        ax.set_xlabel("decoded class")
        ax.set_ylabel("true class")
        bal, acc = balanced_accuracy(yt, yp), float(np.mean(yt == yp))
        ax.set_title(f"{SOURCE_NAMES[s]}\nbalanced accuracy {bal:.2f}", fontsize=9)
        lines.append(f"{SOURCE_NAMES[s]}: balanced accuracy {bal:.2f}, accuracy {acc:.2f} over {len(sel)} windows "
                     f"(chance {1 / k:.2f}; {len(np.unique(yt))} true classes present)")
    fig.tight_layout()
    return png_base64(fig), lines


def augmentation(data: RunData) -> tuple[str | None, list[str]]:
    # pandas only where a table is read or written
    import pandas as pd

    AUG_DEFAULTS = AugmentationConfig()  # what the run used where its config.yaml omits a key

    path = data.run_dir / "feedback_applied.csv"
    aug = data.config.get("augmentation", {})
    cond = aug.get("condition", "?")
    quantities = CONDITION_QUANTITIES.get(cond, ())
    if not path.is_file():
        return None, ["no feedback_applied.csv (the learner's log_feedback was off)"]
    df = pd.read_csv(path)
    if not len(df):
        return None, ["no feedback was applied"]
    if not quantities:
        return None, [f"condition {cond}: no quantity is augmented ({len(df)} transitions got feedback)"]
    plt = agg_pyplot()
    applied = read_json_object(data.run_dir / "applied.json")
    hist = (applied or {}).get("online_bonus_histogram")
    with_applied = bool(hist and sum(hist["counts"]) and applied.get("online_labels") not in (None, "none"))
    n_ax = len(quantities) + with_applied
    fig, axes = plt.subplots(1, n_ax, figsize=(3.6 * n_ax, 3.0), squeeze=False)
    lines = []
    injection = read_json_object(data.run_dir / "injection.json")
    if injection and injection.get("mean_bonus") is not None:
        lines.append(f"applied to the demonstrations (labels {injection.get('labels')}, after the label control and "
                     f"centring): mean bonus {float(injection['mean_bonus']):+.3f} over {injection.get('steps', '?')} steps")
    if applied and applied.get("online_labels") not in (None, "none"):
        agree = applied.get("online_label_agreement")
        lines.append(f"applied to online steps (online labels {applied['online_labels']}, centring "
                     f"{applied.get('centring')}): mean bonus {applied['online_mean_bonus']:+.3f}, SD "
                     f"{applied['online_bonus_sd']:.3f} over {applied['online_bonus_entries']} entries"
                     + (f"; agreement of the labels with the truth {agree:.2f}" if agree is not None else ""))
    if with_applied:
        ax = axes[0][-1]
        counts = np.asarray(hist["counts"], float)
        edges = np.linspace(hist["lo"], hist["hi"], len(counts) + 1)
        centres = (edges[:-1] + edges[1:]) / 2
        ax.bar(centres, counts / counts.sum(), width=edges[1] - edges[0], color="tab:green", alpha=0.7)
        ax.axvline(0, color="k", lw=0.8)
        ax.axvline(applied["online_mean_bonus"], color="tab:red", lw=1.2, ls="--",
                   label=f"mean {applied['online_mean_bonus']:+.3f}")
        ax.set_xlabel("bonus the learner applied (online)")
        ax.set_ylabel("share of entries")
        ax.set_title(f"applied: {applied['online_labels']}, centring {applied.get('centring')}", fontsize=9)
        ax.legend(fontsize=7)
        share = applied.get("online_bonus_positive_share")
        share = float(np.sum(counts[centres > 0]) / counts.sum()) if share is None else float(share)
        lines.append(f"applied online bonus {share:.0%} positive "
                     "(the histogram on the right; the others show the decoded bonus before any control or centring)")
    for ax, q in zip(axes[0], quantities):
        mu = aug.get(f"mu_{q}", getattr(AUG_DEFAULTS, f"mu_{q}"))
        beta = float(aug.get(f"beta_{q}", getattr(AUG_DEFAULTS, f"beta_{q}")))
        for src, part in df.groupby("source"):
            if data.granularity == Granularity.CONTINUOUS:
                b, mask = regressor_bonus(part["error_estimate"].to_numpy(float), mu,
                                          aug.get("continuous_mapping", AUG_DEFAULTS.continuous_mapping))
            else:
                b, mask = classifier_bonus(part["predicted_class"].to_numpy(int), part["confidence"].to_numpy(float), mu,
                                           data.granularity, aug.get("binary_mapping", AUG_DEFAULTS.binary_mapping))
            b = b[mask] * beta
            # each source as a share of its own transitions: the few demonstrations stay visible
            ax.hist(b, bins=40, alpha=0.6, weights=np.full(len(b), 1.0 / max(len(b), 1)), label=f"{src} ({len(b)})")
            lines.append(f"decoded {q} bonus before any control or centring, {src} transitions: mean {b.mean():+.3f}, "
                         f"median {np.median(b):+.3f}, {np.mean(b > 0):.0%} positive, over {len(b)} transitions")
        ax.set_xlabel(f"decoded beta_{q} * c * mu_{q}[y] (raw)")
        ax.set_ylabel("share of transitions")
        ax.set_title(f"{q} augmentation ({cond})", fontsize=9)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return png_base64(fig), lines


def _pct(a, q) -> float:
    return float(np.percentile(a, q)) if len(a) else float("nan")


def throughput(data: RunData) -> tuple[str | None, list[tuple[str, str]]]:
    """A figure (env steps over time, latency histograms) and a table of (what, value)."""
    rows: list[tuple[str, str]] = []
    df = data.evals
    if len(df) > 1 and "wall_s" in df:
        d_steps, d_wall = df["env_steps"].iloc[-1] - df["env_steps"].iloc[0], df["wall_s"].iloc[-1] - df["wall_s"].iloc[0]
        if d_wall > 0:
            rows.append(("env steps per second (between first and last evaluation, injected included)",
                         f"{d_steps / d_wall:.0f}"))
        rows.append(("wall time at the last evaluation", f"{df['wall_s'].iloc[-1]:.0f} s"))
    lat_dec = np.array([v[4] for v in data.feedback.values()])
    w2f, w2l, w2l_src = [], [], []
    for w, (log_ns, *_rest) in data.feedback.items():
        win = data.windows.get(w)
        if win is not None and win[2] > 0:
            w2f.append((log_ns - win[2]) / 1e6)
    recv = data.run_dir / "feedback_received.csv"
    if recv.is_file() and data.windows:
        arr = np.loadtxt(recv, delimiter=",", dtype=np.int64, ndmin=2)
        for w, t_ns in arr:
            win = data.windows.get(int(w))
            if win is not None and win[2] > 0:
                w2l.append((t_ns - win[2]) / 1e6)
                w2l_src.append(win[0])
    w2f, w2l, w2l_src = np.array(w2f), np.array(w2l), np.array(w2l_src)
    if data.feedback:
        t = np.array([v[0] for v in data.feedback.values()])
        span = (t.max() - t.min()) / 1e9
        rows.append(("windows decoded", f"{len(data.feedback)}" + (f" ({len(t) / span:.1f} per second)" if span > 0 else "")))
    if data.episodes:
        e = np.array(data.episodes)
        span = (e.max() - e.min()) / 1e9
        rows.append(("online episodes recorded", f"{len(e)}" + (f" ({len(e) / span:.2f} per second)" if span > 0 else "")))
    for name, a in (("decode latency per batch (decoder)", lat_dec),
                    ("window published -> feedback recorded", w2f),
                    ("window published -> feedback at the learner", w2l),
                    # the phases apart: recorded windows feed the injection, the participant's the online phase
                    ("  of which recorded windows (injection phase)", w2l[w2l_src == 0] if len(w2l) else w2l),
                    ("  of which the simulated participant's (online phase)", w2l[w2l_src == 1] if len(w2l) else w2l),
                    ("  of which live windows (online phase)", w2l[w2l_src == 2] if len(w2l) else w2l)):
        if len(a):
            rows.append((name, f"p50 {_pct(a, 50):.1f} ms, p99 {_pct(a, 99):.1f} ms (n = {len(a)})"))
    if not data.status and not len(lat_dec):
        return None, rows
    plt = agg_pyplot()
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(8, 3.0))
    if data.status:
        st = np.array(data.status, float)
        ax.plot((st[:, 0] - st[0, 0]) / 1e9, st[:, 1], lw=1.2)
        ax.set_xlabel("wall time (s since the first status)")
        ax.set_ylabel("env steps (injected included)")
        ax.grid(alpha=0.3)
        ax.set_title("progress", fontsize=9)
    for name, a in (("decode", lat_dec), ("window -> feedback", w2f), ("window -> learner", w2l)):
        a = a[np.isfinite(a) & (a > 0)] if len(a) else a
        if len(a):
            ax2.hist(a, bins=np.logspace(np.log10(max(a.min(), 1e-3)), np.log10(a.max() + 1e-3), 40), alpha=0.5, label=name)
    ax2.set_xscale("log")
    ax2.set_xlabel("latency (ms)")
    ax2.set_ylabel("windows")
    ax2.legend(fontsize=7)
    ax2.set_title("latency", fontsize=9)
    fig.tight_layout()
    return png_base64(fig), rows


# -- the page ---------------------------------------------------------------------------------------
CSS = """body{font-family:system-ui,sans-serif;max-width:960px;margin:2em auto;padding:0 1em;color:#222}
h1{font-size:1.5em}h2{font-size:1.15em;margin-top:1.8em;border-bottom:1px solid #ddd}
img{max-width:100%;display:block;margin:.5em 0}table{border-collapse:collapse;font-size:.9em}
td,th{border:1px solid #ddd;padding:.25em .6em;text-align:left}.note{color:#a33}code{background:#f4f4f4}"""


def _section(title: str, img: str | None, lines: list[str], alt: str, mime: str = "image/png") -> str:
    out = [f"<h2>{html.escape(title)}</h2>"]
    if img:
        out.append(f'<img alt="{html.escape(alt)}" src="data:{mime};base64,{img}">')
    out += [f"<p>{html.escape(s)}</p>" for s in lines]
    return "\n".join(out)


def write_report(run_dir: str | Path, bag: str | Path | None = None, out: str | Path | None = None,
                 video: bool = True, video_options: VideoConfig | None = None, references: bool = True) -> Path:
    """Write ``RUN_DIR/report.html`` (or ``out``); returns its path."""
    data = load_run(run_dir, bag)
    out = Path(out) if out else data.run_dir / "report.html"
    cfg, aug = data.config, data.config.get("augmentation", {})
    parts = [f"<!doctype html><html lang=en><head><meta charset=utf-8><title>NeuroLoop run {html.escape(data.run_dir.name)}"
             f"</title><style>{CSS}</style></head><body>",
             f"<h1>NeuroLoop run <code>{html.escape(data.run_dir.name)}</code></h1>",
             "<p>" + html.escape(f"condition {aug.get('condition', '?')}, labels {aug.get('labels', '?')}, "
                                 f"granularity {data.granularity}, finetune threshold "
                                 f"{cfg.get('demos', {}).get('finetune_threshold', '?')}, seed {cfg.get('seed', '?')}, "
                                 f"{cfg.get('env_id', '?')}; bag {data.bag or 'none'}") + "</p>"]
    parts += [f'<p class="note">{html.escape(n)}</p>' for n in data.notes]
    img, lines = learning_curve(data, references)
    parts.append(_section("Learning curve", img, lines, "learning curve"))
    img, lines = feedback_timeline(data)
    parts.append(_section("Feedback timeline", img, lines, "feedback timeline"))
    img, lines = confusion(data)
    parts.append(_section("Decoded vs true label", img, lines, "confusion matrix"))
    img, lines = augmentation(data)
    parts.append(_section("Applied augmentation", img, lines, "augmentation distribution"))
    img, rows = throughput(data)
    parts.append(_section("Throughput and latency", img, [], "throughput and latency"))
    if rows:
        parts.append("<table>" + "".join(f"<tr><td>{html.escape(a)}</td><td>{html.escape(b)}</td></tr>" for a, b in rows)
                     + "</table>")
    parts.append(_video_section(data, out, video, video_options or VideoConfig()))
    parts.append("</body></html>")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(parts))
    return out


def _video_section(data: RunData, out: Path, video: bool, options: VideoConfig) -> str:
    title = "The final policy"
    if not video:
        return _section(title, None, ["video not rendered (--no-video)"], "")
    if not (data.run_dir / "checkpoint.pt").is_file():
        return _section(title, None, ["no checkpoint.pt in the run directory: nothing to render"], "")

    gif = out.with_name(out.stem + "_policy.gif")
    try:
        info = render_run_video(data.run_dir, gif, options)
    except VideoError as exc:
        return _section(title, None, [f"could not render offscreen: {exc}"], "")
    b64 = base64.b64encode(gif.read_bytes()).decode()
    gif.unlink()
    ok = sum(info["successes"])
    return _section(title, b64, [f"policy v{info['policy_version']} at {info['env_steps']} env steps, deterministic, "
                                 f"evaluation seeds {', '.join(map(str, info['seeds']))}: {ok} of {len(info['seeds'])} "
                                 f"solved (MuJoCo offscreen, {info['backend']}, one frame per {options.stride} env steps)"],
                    "final policy video", mime="image/gif")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="nl report", description="write a run's self-contained HTML report page")
    ap.add_argument("run_dir")
    ap.add_argument("--bag", help="the run's bag (default: from the run's params.yaml)")
    ap.add_argument("--out", help="output file (default RUN_DIR/report.html)")
    ap.add_argument("--no-video", action="store_true", help="skip rendering the final policy")
    ap.add_argument("--no-references", action="store_true", help="leave out the committed reference curves")
    add_config_options(ap, VideoConfig, "the final policy's video", prefix="video_")
    ns = ap.parse_args(argv)
    try:
        path = write_report(ns.run_dir, ns.bag, ns.out, video=not ns.no_video, references=not ns.no_references,
                            video_options=config_from_options(ns, VideoConfig, prefix="video_"))
    except (FileNotFoundError, NotARunError, ConfigError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
