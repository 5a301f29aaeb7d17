"""Tables and figure of the signal study (docs/results/signal/README.md) from the runs of run.sh.

    .venv/bin/python docs/results/signal/make.py [--runs runs/signal] [--out docs/results/signal]

A rerun of the sweep preset (`./nl sweep run --preset signal_online`, section 5) gets tables of its own
with `--runs runs/sweeps/signal_online/trials --out runs/signal_online_tables`.

Copies each finished run's results.csv, injection.json, config.yaml, machine.txt and time.txt from
RUNS/<name>-s<seed>/ into docs/results/signal/runs/ (committed; a run already copied is refreshed),
then writes, from the committed copies only:
  per_seed.csv   one row per run: condition, labels, method, updates_per_env_step, seed, machine,
                 steps_to_0.5, steps_to_0.9, wall_s_to_0.9, label_balanced_accuracy, mean_bonus (the
                 demonstrations'), and what the run applied to its online steps (applied.json):
                 online_mean_bonus, online_bonus_sd, online_label_agreement, centring
  arms.csv       per arm and update rate: seeds, medians to 0.9, the mean applied online bonus
  time.csv       wall and CPU seconds of each run (CPU time does not move with the machine's load)
  utd.csv        per Baseline schedule: median steps, wall and CPU time to 0.9 over its seeds; the tuned
                 Baseline (column tuned) is the schedule with the shortest median CPU time to 0.9, the
                 robot-time one (tuned_robot_time) the fewest median env steps, the wall-time one
                 (tuned_wall_time) the least median wall time; paired.csv pairs every arm with both (each run is one
                 process on one torch thread that ends at 0.9, so its CPU time is its wall time with a
                 core to itself; the session clocks of runs that shared the machine with other work
                 are longer by however busy it was, see time.csv)
  paired.csv     per method and labels, paired by seed: steps, wall and CPU time to 0.9 minus the tuned
                 Baseline's (and at any other schedule a method ran at, minus that schedule's
                 Baseline), and decoded minus shuffled / constant (the labels' information); rows
                 "mean of n" give each mean with its 95 % t interval
  signal.png     steps and wall time to 0.9 against updates per env step (Baseline), and the eval
                 success curves of the arms at the tuned schedule
Steps to a level are interpolated between the two evaluations around it (experiments.stats.steps_to);
a run that ends before a level has it empty. Only runs of one machine are compared: make.py stops if
the committed runs name more than one (machine.txt), or more than one CPU model where they record it
(cpu.txt: family, model, stepping; two EPYC generations with AVX2 share one machine.txt).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
sys.path.insert(0, str(ROOT / "neuroloop_nodes"))

from neuroloop_nodes.experiments.stats import steps_to, t_ci  # noqa: E402

COMMITTED = HERE / "runs"  # --out OUT: OUT/runs
OUT = HERE  # where the tables and the figure go
PER_SEED_COLUMNS = ["condition", "labels", "method", "updates_per_env_step", "seed", "machine", "steps_to_0.5",
                    "steps_to_0.9", "wall_s_to_0.9", "label_balanced_accuracy", "mean_bonus",
                    # what the run applied to its online steps (applied.json; empty for runs made before it)
                    "online_mean_bonus", "online_bonus_sd", "online_label_agreement", "centring"]
FILES = ("results.csv", "injection.json", "config.yaml", "machine.txt", "cpu.txt", "time.txt", "closed_loop.json",
         "applied.json")
# decoded online feedback minus each control of the same method (the labels' information)
CONTROLS = ("shuffled", "constant", "shuffled_online", "constant_matched", "episode_mean", "oracle")


def _decoder_of(method: str) -> str:
    """" (decoder X)" where a method names another closed-loop decoder than the bundle (decoder=X)."""
    got = [w.split("=", 1)[1] for w in method.split() if w.startswith("decoder=")]
    return f" ({got[0]})" if got else ""


def copy_runs(src: Path) -> None:
    """Bring finished runs (results.csv and time.txt written) into the committed folder."""
    COMMITTED.mkdir(exist_ok=True)
    for run in sorted(src.glob("*-s[0-9]*")):
        t = run / "time.txt"
        if not (run / "results.csv").is_file() or not t.is_file() or "wall_s" not in t.read_text():
            continue  # still running (time.txt is written when the process ends)
        # another closed-loop decoder's runs share the trial names of the bundle's (signal_watch, signal_watch_sequence):
        # their copies are named by it, so neither overwrites the other
        cl = json.loads((run / "closed_loop.json").read_text()) if (run / "closed_loop.json").is_file() else {}
        tag = f"{cl['decoder_fitting']}-" if cl.get("decoder_fitting") else ""
        dst = COMMITTED / (run.name if run.name.startswith(tag) else tag + run.name)
        dst.mkdir(exist_ok=True)
        for f in FILES:
            if (run / f).is_file():
                shutil.copy2(run / f, dst / f)


def online_labels(cfg: dict) -> str:
    """The online feedback's label control: feedback.mode (off: none), or augmentation.online_labels in
    the configurations written before it."""
    mode = (cfg.get("feedback") or {}).get("mode", "off")
    return (mode if mode != "off" else "") or cfg["augmentation"].get("online_labels", "")


def labels_of(cfg: dict) -> str:
    """The arm's labels: the online feedback's where the run applied online feedback (the live loop's
    runs, docs/results/live/run.sh), else the demonstrations'."""
    a = cfg["augmentation"]
    return "none" if a["condition"] == "baseline" else (online_labels(cfg) or a["labels"])


def method_of(cfg: dict, closed_loop: dict | None = None) -> str:
    drive = (closed_loop or {}).get("participant_drive", "both")
    m = _method_of(cfg)
    if (closed_loop or {}).get("decoder_fitting"):  # another closed-loop decoder (signal_watch: watch)
        m += f" decoder={closed_loop['decoder_fitting']}"
    return m if drive == "both" else f"{m} drive={drive}"  # the participant reacts to one part alone


def _method_of(cfg: dict) -> str:
    a = cfg["augmentation"]
    c = a["condition"]
    if c == "baseline":
        return "baseline"
    if online_labels(cfg):  # online feedback from the causal participant; the demonstrations' bonus 0
        assert a["labels"] == "constant" and a.get("centre"), "online-feedback runs inject with a zero bonus"
        if c == "prioritization":  # the priority bonus's own mu
            m = f"online prioritization mu_priority={list(a['mu_priority'])}"
        elif c == "label_model":  # the model's strength and what it is fitted on
            m = (f"online label_model beta={a.get('beta_label_model', 1.0):g} "
                 f"fit={a.get('label_model_fit', 'update_batch')}"
                 + (f" decay={a['label_model_decay_steps']}" if a.get("label_model_decay_steps") else "")
                 + f" mu_q={list(a['mu_q'])}")
        else:
            use = "q_augmentation" if c == "q_augmentation" else f"{c} beta_bc={a.get('beta_bc', 1.0):g}"  # advantage_bc
            m = f"online {use} mu_q={list(a['mu_q'])}"
        m += " centred" if a.get("online_centre") else ""
        m += "" if a.get("q_bonus_on_relabelled", True) else " kept-goals"
        if a.get("online_centring", "all_steps") != "all_steps":  # committed runs keep their method's name
            m += f" centring={a['online_centring']}"
        return m + f" {cfg.get('demos', {}).get('granularity', 'binary')}"
    if c == "bc":
        m = f"bc q_filter={str(a['bc_q_filter']).lower()} beta_bc={a['beta_bc']:g} mu_bc={list(a['mu_bc'])}"
    elif c == "q_augmentation":
        m = f"q_augmentation mapping={a['binary_mapping']} mu_q={list(a['mu_q'])}"
        if a.get("centre"):
            m += " centred"
        if not a.get("q_bonus_on_relabelled", True):  # the bonus only where the goal was kept
            m += " kept-goals"
    else:
        m = c
    if a.get("confidence_gate", 0.0) > 0:
        m += f" gate={a['confidence_gate']:g}"
    if a.get("bc_decay_steps", 0):
        m += f" decay={a['bc_decay_steps']}"
    g = cfg.get("demos", {}).get("granularity", "binary")
    if g != "binary":  # the labels' granularity: continuous = the per-step action error
        m += f" {g}"
    return m


def load_runs() -> pd.DataFrame:
    rows, curves = [], {}
    for run in sorted(COMMITTED.glob("*-s[0-9]*")):
        cfg = yaml.safe_load((run / "config.yaml").read_text())
        res = pd.read_csv(run / "results.csv").sort_values("env_steps")
        inj = json.loads((run / "injection.json").read_text()) if (run / "injection.json").is_file() else {}
        tm = dict(zip(*[iter((run / "time.txt").read_text().split())] * 2)) if (run / "time.txt").is_file() else {}
        s, y, w = res["env_steps"].to_numpy(float), res["success_rate"].to_numpy(float), res["wall_s"].to_numpy(float)
        s9 = steps_to(s, y, 0.9)
        wall9 = float(np.interp(s9, s, w)) if np.isfinite(s9) else float("nan")
        sch = cfg["schedule"]
        upd = sch["gradient_steps"] / (sch["every"] * (1 if sch["unit"] == "steps" else cfg["max_episode_steps"]))
        cond = cfg["augmentation"]["condition"]
        bacc = inj.get("label_balanced_accuracy")
        ap = json.loads((run / "applied.json").read_text()) if (run / "applied.json").is_file() else {}
        cl = json.loads((run / "closed_loop.json").read_text()) if (run / "closed_loop.json").is_file() else {}
        a = cfg["augmentation"]
        centring = ap.get("centring") or ("" if not online_labels(cfg) or cond == "baseline" else
                                          (a.get("online_centring", "all_steps") if a.get("centre") or a.get("online_centre") else "off"))
        rows.append({
            "condition": cond, "labels": labels_of(cfg),
            "method": method_of(cfg, cl), "updates_per_env_step": round(upd, 4), "seed": int(cfg["seed"]),
            "machine": (run / "machine.txt").read_text().strip() if (run / "machine.txt").is_file() else "",
            "steps_to_0.5": steps_to(s, y, 0.5), "steps_to_0.9": s9, "wall_s_to_0.9": wall9,
            "label_balanced_accuracy": float("nan") if bacc is None else bacc,
            "mean_bonus": inj.get("mean_bonus", 0.0) or 0.0,
            "online_mean_bonus": ap.get("online_mean_bonus", float("nan")) if ap.get("feedback_episodes") else
            (0.0 if ap else float("nan")),
            "online_bonus_sd": ap.get("online_bonus_sd", float("nan")) if ap.get("feedback_episodes") else
            (0.0 if ap else float("nan")),
            "online_label_agreement": float("nan") if ap.get("online_label_agreement") is None else ap["online_label_agreement"],
            "centring": "none" if centring in ("", "none") else centring,
            "_cpu": (run / "cpu.txt").read_text().strip() if (run / "cpu.txt").is_file() else "",
            "_granularity": cfg.get("demos", {}).get("granularity", "binary") if cond != "baseline" else "",
            "_run": run.name, "_wall_s": float(tm.get("wall_s", "nan")),
            "_cpu_s": float(tm.get("user_s", "nan")) + float(tm.get("sys_s", "nan")),
            "_last_step": int(s[-1]), "_final": float(y[-1])})
        curves[run.name] = res[["env_steps", "success_rate"]]
    df = pd.DataFrame(rows)
    machines = sorted(set(df["machine"])) if len(df) else []
    if len(machines) > 1:
        raise SystemExit(f"{COMMITTED}: runs from more than one machine {machines}; a comparison runs on one")
    # machine.txt names two EPYC generations alike; cpu.txt (family, model, stepping) tells them apart
    models = sorted(set(df["_cpu"]) - {""}) if len(df) else []
    if len(models) > 1:
        raise SystemExit(f"{COMMITTED}: runs from more than one CPU model {models} (cpu.txt); a comparison runs on one")
    return df, curves


def tuned_baseline(df: pd.DataFrame) -> pd.DataFrame:
    b = df[df["condition"] == "baseline"]
    rows = []
    for u, g in b.groupby("updates_per_env_step"):
        reached = g["steps_to_0.9"].notna()
        rows.append({"updates_per_env_step": u, "seeds": len(g), "reached_0.9": int(reached.sum()),
                     "median_steps_to_0.9": g["steps_to_0.9"].median() if reached.all() else float("nan"),
                     "median_wall_s_to_0.9": g["wall_s_to_0.9"].median() if reached.all() else float("nan"),
                     "median_cpu_s": g["_cpu_s"].median() if reached.all() else float("nan"),
                     "steps_to_0.9": " / ".join(f"{v:.0f}" if np.isfinite(v) else "-" for v in g["steps_to_0.9"]),
                     "wall_s_to_0.9": " / ".join(f"{v:.0f}" if np.isfinite(v) else "-" for v in g["wall_s_to_0.9"])})
    t = pd.DataFrame(rows)
    if len(t):
        ok = t[t["seeds"] >= 3]
        pool = ok if len(ok) else t
        for name, col in (("tuned", "median_cpu_s"), ("tuned_robot_time", "median_steps_to_0.9"),
                          ("tuned_wall_time", "median_wall_s_to_0.9")):
            best = pool[col].idxmin() if pool[col].notna().any() else None
            t[name] = [i == best for i in t.index]
    return t


def arms_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per arm and update rate: seeds, medians to 0.9 and the mean of what the runs applied online
    (the mean-matched controls' mean bonus should equal decoded's)."""
    rows = []
    for (cond, method, labels, u), g in df.groupby(["condition", "method", "labels", "updates_per_env_step"]):
        reached = g["steps_to_0.9"].notna()
        rows.append({"arm": "baseline" if cond == "baseline" else f"{method} {labels}", "labels": labels,
                     "centring": ",".join(sorted(set(g["centring"]))), "updates_per_env_step": u, "seeds": len(g),
                     "reached_0.9": int(reached.sum()),
                     "median_steps_to_0.9": g["steps_to_0.9"].median() if reached.all() else float("nan"),
                     "median_wall_s_to_0.9": g["wall_s_to_0.9"].median() if reached.all() else float("nan"),
                     "median_cpu_s": g["_cpu_s"].median() if reached.all() else float("nan"),
                     "online_mean_bonus": g["online_mean_bonus"].mean(), "online_bonus_sd": g["online_bonus_sd"].mean(),
                     "online_label_agreement": g["online_label_agreement"].mean(),
                     "machine": ",".join(sorted(set(g["machine"]))), "cpu": ",".join(sorted(set(g["_cpu"])))})
    return pd.DataFrame(rows)


def paired(df: pd.DataFrame, tuned_u: float, extra_refs: dict | None = None) -> pd.DataFrame:
    """Paired by seed at one update rate: each arm minus that rate's Baseline ("tuned baseline" at
    the tuned one) and minus ``extra_refs`` (name -> the rows of a Baseline at another rate: the
    robot-time and wall-time tuned ones), and decoded minus each control of its method."""
    at = df[df["updates_per_env_step"] == tuned_u]
    base = at[at["condition"] == "baseline"].set_index("seed")
    rows = []
    for (method, labels), g in at[at["condition"] != "baseline"].groupby(["method", "labels"]):
        g = g.set_index("seed")
        refs = [(n, r.set_index("seed")) for n, r in (extra_refs or {}).items()]
        for ref_name, ref in [("tuned baseline", base)] + refs + [
                (f"{method} {other}", at[(at["method"] == method) & (at["labels"] == other)].set_index("seed"))
                for other in CONTROLS if labels == "decoded"]:
            if ref.empty:
                continue
            for seed in sorted(set(g.index) & set(ref.index)):
                rows.append({"method": method, "labels": labels, "minus": ref_name, "seed": seed,
                             "steps_to_0.9_difference": g.at[seed, "steps_to_0.9"] - ref.at[seed, "steps_to_0.9"],
                             "wall_s_to_0.9_difference": g.at[seed, "wall_s_to_0.9"] - ref.at[seed, "wall_s_to_0.9"],
                             "cpu_s_to_0.9_difference": g.at[seed, "_cpu_s"] - ref.at[seed, "_cpu_s"],
                             "steps_to_0.5_difference": g.at[seed, "steps_to_0.5"] - ref.at[seed, "steps_to_0.5"]})
    t = pd.DataFrame(rows, columns=["method", "labels", "minus", "seed", "steps_to_0.9_difference",
                                    "wall_s_to_0.9_difference", "cpu_s_to_0.9_difference", "steps_to_0.5_difference"])
    summary = []
    for (method, labels, minus), g in t.groupby(["method", "labels", "minus"], sort=False):
        row = {"method": method, "labels": labels, "minus": minus, "seed": f"mean of {len(g)}"}
        for col in ("steps_to_0.9_difference", "wall_s_to_0.9_difference", "cpu_s_to_0.9_difference",
                    "steps_to_0.5_difference"):
            d = g[col].dropna().to_numpy(float)
            if len(d) == 0:
                continue
            m, h = t_ci(d)
            row[col] = f"{m:+,.0f} (95 % t CI {m - h:+,.0f} to {m + h:+,.0f}, {len(d)} seeds)" if len(d) > 1 else f"{m:+,.0f}"
        summary.append(row)
    for col in ("steps_to_0.9_difference", "wall_s_to_0.9_difference", "cpu_s_to_0.9_difference",
                "steps_to_0.5_difference"):
        t[col] = t[col].round()
    return pd.concat([t, pd.DataFrame(summary)])


def figure(df: pd.DataFrame, curves: dict, utd: pd.DataFrame, tuned_u: float | None, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    b = df[df["condition"] == "baseline"]
    for ax, col, label in ((axes[0], "steps_to_0.9", "env steps to 0.9 (k)"),
                           (axes[1], "_cpu_s", "CPU time to 0.9 (min; one run per core)")):
        scale = 1e3 if col == "steps_to_0.9" else 60.0
        ax.scatter(b["updates_per_env_step"], b[col] / scale, color="0.5", s=18, label="Baseline, one seed")
        if len(utd):
            med = utd.sort_values("updates_per_env_step")
            mcol = "median_steps_to_0.9" if col == "steps_to_0.9" else "median_cpu_s"
            ax.plot(med["updates_per_env_step"], med[mcol] / scale, "k-o", label="Baseline, median")
        for (method, labels), g in df[(df["condition"] != "baseline")].groupby(["method", "labels"]):
            if labels == "decoded":
                ax.scatter(g["updates_per_env_step"], g[col] / scale, marker="x", s=30,
                           label=f"{method.split()[0]} decoded{_decoder_of(method)}")
        ax.set_xscale("log")
        ax.set_xlabel("gradient steps per env step")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    ax = axes[2]
    if tuned_u is not None:
        at = df[df["updates_per_env_step"] == tuned_u]
        grid = np.arange(0, max(int(at["_last_step"].max()), 1) + 5000, 5000)
        for (method, labels), g in at.groupby(["method", "labels"]):
            ys = []
            for run in g["_run"]:
                c = curves[run]
                y = np.interp(grid, c["env_steps"], c["success_rate"], right=np.nan)
                y[grid > c["env_steps"].max()] = c["success_rate"].iloc[-1]  # a run stopped at 0.9 stays there
                ys.append(y)
            name = "Baseline" if method == "baseline" else f"{method.split()[0]} {labels}{_decoder_of(method)}"
            ax.plot(grid / 1e3, np.nanmedian(ys, axis=0), label=f"{name} (median of {len(ys)})")
        ax.set_title(f"at {tuned_u:g} gradient steps per env step (tuned Baseline's)", fontsize=9)
    ax.set_xlabel("env steps (k), 25,950 injected included")
    ax.set_ylabel("eval success")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    labels = ", ".join(sorted(g for g in set(df.get("_granularity", [])) if g)) or "no"
    fig.suptitle(f"Signal study, {df['machine'].iloc[0] if len(df) else ''}: FetchPickAndPlace-v4, calibrated LDA, "
                 f"{labels} labels", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", action="append", help="where run.sh (or a sweep) wrote the runs (repeatable: "
                    "e.g. signal_matched's trials and signal_drive_events'); default runs/signal")
    ap.add_argument("--out", default=str(HERE), help="copy the runs to OUT/runs and write the tables in OUT")
    args = ap.parse_args()
    global COMMITTED, OUT
    OUT = Path(args.out)
    COMMITTED = OUT / "runs"
    OUT.mkdir(parents=True, exist_ok=True)
    for src in args.runs or [str(ROOT / "runs" / "signal")]:
        if Path(src).is_dir():
            copy_runs(Path(src))
    df, curves = load_runs()
    if df.empty:
        raise SystemExit(f"no finished runs in {COMMITTED}")
    df = df.sort_values(["condition", "labels", "method", "updates_per_env_step", "seed"])
    out = df[PER_SEED_COLUMNS].copy()
    for c in ("steps_to_0.5", "steps_to_0.9"):
        out[c] = out[c].round().astype("Int64")
    out["wall_s_to_0.9"] = out["wall_s_to_0.9"].round(1)
    out["label_balanced_accuracy"] = out["label_balanced_accuracy"].round(4)
    out["mean_bonus"] = out["mean_bonus"].round(4)
    for c in ("online_mean_bonus", "online_bonus_sd", "online_label_agreement"):
        out[c] = out[c].round(4)
    out.to_csv(OUT / "per_seed.csv", index=False)
    arms = arms_table(df)
    arms.round({"median_steps_to_0.9": 0, "median_wall_s_to_0.9": 1, "median_cpu_s": 1, "online_mean_bonus": 4,
                "online_bonus_sd": 4, "online_label_agreement": 4}).to_csv(OUT / "arms.csv", index=False)
    df[["_run", "condition", "labels", "updates_per_env_step", "seed", "machine", "_wall_s", "_cpu_s", "_last_step",
        "_final"]].rename(columns=lambda c: c.lstrip("_")).rename(
        columns={"wall_s": "process_wall_s", "cpu_s": "process_cpu_s", "final": "final_success"}).round(
        {"process_wall_s": 1, "process_cpu_s": 1, "final_success": 2}).to_csv(OUT / "time.csv", index=False)
    utd = tuned_baseline(df)
    utd.round({"median_steps_to_0.9": 0, "median_wall_s_to_0.9": 1, "median_cpu_s": 1}).to_csv(OUT / "utd.csv",
                                                                                          index=False)
    tuned = utd.loc[utd["tuned"], "updates_per_env_step"] if len(utd) else []
    tuned_u = float(tuned.iloc[0]) if len(tuned) else None
    b = df[df["condition"] == "baseline"]
    extra = {}  # the robot-time and the wall-time tuned Baselines, where they are not this rate's
    for col, what in (("tuned_robot_time", "robot-time"), ("tuned_wall_time", "wall-time")):
        if len(utd) and col in utd and utd[col].any():
            u_best = float(utd.loc[utd[col], "updates_per_env_step"].iloc[0])
            extra[f"{what} tuned baseline ({u_best:g})"] = (u_best, b[b["updates_per_env_step"] == u_best])
    if tuned_u is not None:  # at the tuned schedule first, then at every other one a method ran at
        others = sorted(set(df.loc[df["condition"] != "baseline", "updates_per_env_step"]) - {tuned_u})
        parts = []
        for u in [tuned_u, *others]:
            p = paired(df, u, {n: r for n, (ub, r) in extra.items() if ub != u})
            p.insert(0, "updates_per_env_step", u)
            p["minus"] = p["minus"].where(p["minus"] != "tuned baseline",
                                          "tuned baseline" if u == tuned_u else f"baseline at {u:g}")
            parts.append(p)
        pd.concat(parts).to_csv(OUT / "paired.csv", index=False)
    figure(df, curves, utd, tuned_u, OUT / "signal.png")
    print(out.to_string(index=False))
    print(utd.to_string(index=False))
    print(arms.to_string(index=False))
    if tuned_u is not None:
        t = pd.read_csv(OUT / "paired.csv")
        print(t[t["seed"].astype(str).str.startswith("mean")].to_string(index=False))


if __name__ == "__main__":
    main()
