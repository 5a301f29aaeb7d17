"""Build parity.csv, bisection.csv, curves.png and ../effect/{per_seed.csv, effect.png}
from the runs of run.sh (runs/parity/*).

    .venv/bin/python docs/results/parity/make.py

Ours: every finished runs/parity/<variant>-s<seed>/results.csv (copied to runs/ here, which
is committed, so the tables rebuild without rerunning). The reference rows come from
reference_runs.csv (the reference implementation run on this machine on the same synthetic data;
see README.md for how those were produced).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
sys.path.insert(0, str(ROOT / "neuroloop_nodes"))

from neuroloop_nodes.experiments.tables import PARITY_COLUMNS, parity_row  # noqa: E402

# variant -> (condition written to parity.csv, what differs from the reference profile)
VARIANTS = {
    "ref-baseline": ("baseline", "reference profile"),
    "ref-qaug-oracle-binary": ("q_augmentation_oracle", "reference profile, oracle binary labels"),
    "ref-qaug-decoded-binary": ("q_augmentation_crossfit", "reference profile, cross-fitted binary decoder"),
    "ref-qaug-insample-binary": ("q_augmentation", "reference profile, in-sample binary decoder (leaky, as the reference)"),
    "ref-qaug-oracle-binary-norelabel": ("q_augmentation_oracle", "reference profile but q_bonus_on_relabelled=false"),
    "ref-qaug-oracle-binary-afterclip": ("q_augmentation_oracle", "reference profile but q_bonus_in_clip=false"),
    "ref-qaug-oracle-binary-last": ("q_augmentation_oracle", "reference profile but binary_mapping=last"),
    "ref-qaug-oracle-binary-tdper": ("q_augmentation_oracle", "reference profile but priority_mode=td, alpha 0.6"),
    "ref-qaug-shuffled-binary": ("q_augmentation_shuffled", "reference profile, cross-fitted decoder, labels shuffled"),
    "ref-qaug-calibrated-binary": ("q_augmentation", "reference profile, calibrated binary decoder"),
    "ref-qaug-lda-binary": ("q_augmentation_crossfit_lda", "reference profile, cross-fitted shrinkage-LDA binary decoder"),
    "ref-qaug-decoded-binary-every4": ("q_augmentation_crossfit", "reference profile, cross-fitted binary decoder, "
                                       "10 gradient steps every 4 episodes (5x the updates per env step)"),
    "ref-baseline-every4": ("baseline", "reference profile, 10 gradient steps every 4 episodes"),
    "ref-qaug-decoded-binary-every2": ("q_augmentation_crossfit", "reference profile, cross-fitted binary decoder, "
                                       "10 gradient steps every 2 episodes (10x), stopped at 0.9"),
    "ref-qaug-decoded-binary-every1": ("q_augmentation_crossfit", "reference profile, cross-fitted binary decoder, "
                                       "10 gradient steps every episode (20x), stopped at 0.9"),
    "ref-baseline-every2": ("baseline", "reference profile, 10 gradient steps every 2 episodes, stopped at 0.9"),
    "ref-all-decoded-binary": ("all", "reference profile, cross-fitted binary decoder"),
    "ref-none": ("none", "pure online, no demonstrations"),
    "ours-qaug-oracle-binary": ("q_augmentation_oracle", "neuroloop profile, oracle binary labels"),
    "ours-baseline": ("baseline", "neuroloop profile"),
    # generator v2 (the default data since 2026-12-17; DATASET=data/synthetic or its copy data/calib_mixA)
    "v2A-baseline": ("baseline", "neuroloop profile, generator-v2 data, stopped at 0.8 or 650-700k (seeds 1-3), "
                     "at 0.9 or 1M (seeds 4-5)"),
    "v2-baseline-every4": ("baseline", "neuroloop profile, generator-v2 data, 10 gradient steps every 4 episodes"),
    "v2A-qaug-decoded-cal": ("q_augmentation_calibrated_lda", "neuroloop profile, generator-v2 data, calibrated "
                             "shrinkage-LDA binary decoder, stopped at 0.8 or 650k (seeds 1-3), at 0.9 (4-5)"),
    "v2A-qaug-shuffled-cal": ("q_augmentation_shuffled", "neuroloop profile, generator-v2 data, calibrated LDA, "
                              "labels shuffled"),
    "v2A-qaug-oracle": ("q_augmentation_oracle", "neuroloop profile, generator-v2 data, oracle binary labels"),
    # the zero-mean probe: binary y = 1 (not optimal) -> mu_q[-1] = -1.0 instead of mu_q[1] = -0.1
    "v2A-qaug-decoded-cal-last": ("q_augmentation_calibrated_lda", "neuroloop profile, generator-v2 data, calibrated "
                                  "LDA, binary_mapping=last (not optimal -> -1.0: a bonus of mean about 0)"),
    "v2A-qaug-shuffled-cal-last": ("q_augmentation_shuffled", "neuroloop profile, generator-v2 data, calibrated LDA, "
                                   "labels shuffled, binary_mapping=last"),
    "v2A-all-decoded-cal": ("all", "neuroloop profile, generator-v2 data, calibrated LDA, reward + priority + Q"),
    "v2A-none": ("none", "neuroloop profile, generator-v2 data, pure online (no demonstrations)"),
    # the wall-time configuration: the same run with schedule.overlap and two envs collecting in parallel threads
    "v2A-qaug-decoded-cal-2envs": ("q_augmentation_calibrated_lda", "as v2A-qaug-decoded-cal, with schedule.overlap "
                                   "and schedule.collectors=2, alone on the 2 cores"),
}
# The effect on the default data (generator v2, neuroloop profile): ../effect/{per_seed.csv, effect.png, paired.csv}
EFFECT_V2 = {"v2A-baseline": ("baseline", "none"), "v2A-qaug-decoded-cal": ("q_augmentation", "decoded"),
             "v2A-qaug-shuffled-cal": ("q_augmentation", "shuffled"), "v2A-qaug-oracle": ("q_augmentation", "oracle"),
             "v2A-all-decoded-cal": ("all", "decoded"), "v2A-none": ("none", "none")}
# generator-v2 runs: variant -> (condition, labels, schedule) of ../effect/generator_v2.csv
GENERATOR_V2 = {"v2A-baseline": ("baseline", "none", "paper"), "v2-baseline-every4": ("baseline", "none", "every4")}
IN_PARITY = {"ref-baseline", "ref-qaug-insample-binary", "ref-qaug-decoded-binary", "ref-qaug-oracle-binary",
             "ref-qaug-lda-binary"}
# variant -> (condition, labels) of the generator-v1 effect table (the reference profile, binary labels),
# ../effect/generator_v1/
EFFECT = {"ref-baseline": ("baseline", "none"), "ref-qaug-decoded-binary": ("q_augmentation", "decoded"),
          "ref-qaug-calibrated-binary": ("q_augmentation", "decoded"),
          "ref-qaug-oracle-binary": ("q_augmentation", "oracle"),
          "ref-qaug-shuffled-binary": ("q_augmentation", "shuffled"), "ref-all-decoded-binary": ("all", "decoded"),
          "ref-none": ("none", "none")}
# the decoded condition of the effect table uses this decoder's runs when there are any
DECODED_EFFECT = ("ref-qaug-calibrated-binary", "ref-qaug-decoded-binary")


def _finished_runs() -> list[tuple[str, Path]]:
    """(run name, results.csv) of every finished run: runs/parity/* when present (copied into
    runs/ here for the record), else the committed copies in runs/ of this folder."""
    committed = HERE / "runs"
    live = ROOT / "runs" / "parity"
    out = {}
    for d in sorted(live.glob("*-s*")) if live.is_dir() else []:
        log, res = d / "log.txt", d / "results.csv"
        if res.is_file() and log.is_file() and '"status"' in log.read_text()[-2000:]:
            committed.mkdir(exist_ok=True)  # only finished or deliberately stopped runs count
            (committed / f"{d.name}.csv").write_text(res.read_text())
            (committed / f"{d.name}.machine").write_text(_this_machine() + "\n")
    for res in sorted(committed.glob("*.csv")):
        out[res.stem] = res
    return sorted(out.items())


def main() -> None:
    rows, bis, curves, effect, effect_v2 = [], [], [], [], []
    for name, res in _finished_runs():
        m = re.fullmatch(r"(.+)-s(\d+)", name)
        if not m or m.group(1) not in VARIANTS:
            continue
        variant, seed = m.group(1), int(m.group(2))
        cond, what = VARIANTS[variant]
        row = parity_row("neuroloop", cond, seed, res)
        df = pd.read_csv(res)
        bis.append({"variant": variant, "differs": what, **row, "last_step": int(df["env_steps"].max())})
        if variant in IN_PARITY:
            rows.append(row)
        machine = res.with_suffix(".machine")
        df = df.assign(variant=variant)
        if machine.is_file():
            df.attrs["machine"] = machine.read_text().strip()
        curves.append(df)
        if variant in EFFECT:
            effect.append((variant, seed, df))
        if variant in EFFECT_V2:
            effect_v2.append((variant, seed, df))
    ref = HERE / "reference_runs.csv"
    if ref.is_file():
        rows = pd.read_csv(ref).to_dict("records") + rows
    steps = [c for c in PARITY_COLUMNS if c.startswith("steps_to")]
    table = pd.DataFrame(rows, columns=PARITY_COLUMNS)
    table[steps] = table[steps].astype("Int64")
    table.to_csv(HERE / "parity.csv", index=False)
    bis = pd.DataFrame(bis)
    if len(bis):
        bis[steps] = bis[steps].astype("Int64")
    bis.to_csv(HERE / "bisection.csv", index=False)
    if curves:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(8, 4.5))
        for (variant, seed), g in pd.concat(curves).groupby(["variant", "seed"]):
            g = g.sort_values("env_steps")
            ax.plot(g["env_steps"] / 1e3, g["success_rate"], label=f"{variant} s{seed}", lw=1.3)
        _save_curves(fig, ax, "Ours, paper schedule, synthetic passive data", HERE / "curves.png")
    write_effect(effect, EFFECT, HERE.parent / "effect" / "generator_v1", DECODED_EFFECT, 16_200, "generator v1, "
                 "reference profile")
    write_effect(effect_v2, EFFECT_V2, HERE.parent / "effect", ("v2A-qaug-decoded-cal",), 25_950,
                 "generator v2 (default), neuroloop profile", window=(200_000, 350_000))  # runs stop at 0.8
    write_generator_v2(curves)
    write_schedule_probe(curves)
    write_utd(curves)
    write_walltime(curves)
    write_default_runs()
    print(f"wrote {HERE / 'parity.csv'} ({len(rows)} rows), bisection.csv ({len(bis)} runs), "
          f"../effect/per_seed.csv ({len(effect)} runs)")


def _save_curves(fig, ax, title: str, path: Path) -> None:
    """Axes, title and file of a success-against-env-steps figure (curves.png, generator_v2.png)."""
    ax.set_xlabel("env steps (thousands, injected included)")
    ax.set_ylabel("eval success (25 episodes)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def write_effect(effect: list, mapping: dict, out: Path, decoded_pref: tuple, injected: int, what: str,
                 window: tuple = (200_000, 400_000)) -> None:
    """per_seed.csv, effect.png and paired.csv of one effect study in ``out``; ``mapping``: variant ->
    (condition, labels); of several decoded variants, the first of ``decoded_pref`` with runs counts."""
    import numpy as np
    from scipy import stats as st

    from neuroloop_nodes.experiments.stats import steps_to
    from neuroloop_nodes.experiments.tables import EFFECT_COLUMNS

    out.mkdir(parents=True, exist_ok=True)
    have = {v for v, _, _ in effect}
    decoded = next((v for v in decoded_pref if v in have), None)
    effect = [e for e in effect if mapping[e[0]][1] != "decoded" or e[0] == decoded or mapping[e[0]][0] != "q_augmentation"]
    rows = []
    for variant, seed, df in effect:
        cond, labels = mapping[variant]
        df = df.sort_values("env_steps")
        s, y = df["env_steps"].to_numpy(), df["success_rate"].to_numpy()
        rows.append({"condition": cond, "labels": labels, "seed": seed,
                     "steps_to_0.5": steps_to(s, y, 0.5), "steps_to_0.9": steps_to(s, y, 0.9),
                     "final_success": float(y[-1])})
    t = pd.DataFrame(rows, columns=EFFECT_COLUMNS)
    for c in ("steps_to_0.5", "steps_to_0.9"):
        t[c] = t[c].round().astype("Int64")
    t.sort_values(["condition", "labels", "seed"]).to_csv(out / "per_seed.csv", index=False)
    if not effect:
        return
    write_paired(effect, out, mapping, *window)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    groups: dict = {}
    for variant, seed, df in effect:
        groups.setdefault(mapping[variant], []).append(df)
    for (cond, labels), dfs in sorted(groups.items()):
        # A run that stopped at its success target (eval.stop_at_success, 0.8 or 0.9 here) is held at its
        # last evaluation; one that ended otherwise counts only up to its end. Cutting every curve at the
        # shortest run would hide the slower seeds, which are the ones still running.
        grid = np.arange(0, max(d["env_steps"].max() for d in dfs) + 1, 10_000)
        ys = []
        for d in dfs:
            d = d.sort_values("env_steps")
            y = np.interp(grid, d["env_steps"], d["success_rate"])
            if d["success_rate"].iloc[-1] < 0.8:
                y[grid > d["env_steps"].max()] = np.nan
            ys.append(y)
        ys = np.array(ys)
        n_at = (~np.isnan(ys)).sum(axis=0)
        keep = n_at >= min(2, len(dfs))
        grid, ys, n_at = grid[keep], ys[:, keep], n_at[keep]
        m = np.nanmean(ys, axis=0)
        if len(dfs) > 1:  # 95 % t interval over the seeds at each point
            h = st.t.ppf(0.975, n_at - 1) * np.nanstd(ys, axis=0, ddof=1) / np.sqrt(n_at)
            lo, hi = m - h, m + h
        else:  # one seed: the 95 % Wilson interval of its 25 evaluation episodes
            n, z = 25, 1.96
            c = (m + z * z / (2 * n)) / (1 + z * z / n)
            h = z * np.sqrt(m * (1 - m) / n + z * z / (4 * n * n)) / (1 + z * z / n)
            lo, hi = c - h, c + h
        lab = f"{cond} ({labels}, {len(dfs)} seed{'s' if len(dfs) > 1 else ''})"
        ax.plot(grid / 1e3, m, label=lab, lw=1.6)
        ax.fill_between(grid / 1e3, np.clip(lo, 0, 1), np.clip(hi, 0, 1), alpha=0.15)
    ax.set_xlabel(f"env steps (thousands, {injected:,} injected included)")
    ax.set_ylabel("eval success (25 episodes)")
    ax.set_title(f"Q-Augmentation vs Baseline, passive synthetic data, binary, paper schedule; {what}\n"
                 "mean and 95 % interval (t over seeds; Wilson over episodes for one seed); runs stopped at their "
                 "target held at their last evaluation", fontsize=8)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "effect.png", dpi=120)


SCHEDULE_PROBE = {"ref-baseline-every4": "baseline", "ref-qaug-decoded-binary-every4": "q_augmentation (decoded)"}


def write_schedule_probe(curves: list) -> None:
    """effect/schedule_every4.csv: runs at 10 gradient steps every 4 episodes (5x the paper's updates per
    env step): first evaluation at or above each level, its env step and the run's wall seconds there."""
    rows = []
    for df in curves:
        v = df["variant"].iloc[0]
        if v not in SCHEDULE_PROBE:
            continue
        df = df.sort_values("env_steps")
        row = {"condition": SCHEDULE_PROBE[v], "seed": int(df["seed"].iloc[0]), "last_step": int(df["env_steps"].max()),
               "final_success": float(df["success_rate"].iloc[-1]), "max_success": float(df["success_rate"].max())}
        for lvl in (0.1, 0.3, 0.5, 0.9):
            hit = df[df["success_rate"] >= lvl]
            row[f"step_to_{lvl}"] = int(hit["env_steps"].iloc[0]) if len(hit) else None
            row[f"wall_s_to_{lvl}"] = round(float(hit["wall_s"].iloc[0])) if len(hit) else None
        rows.append(row)
    if rows:
        t = pd.DataFrame(rows).sort_values(["condition", "seed"])
        for c in t.columns:
            if c.startswith(("step_to", "wall_s_to")):
                t[c] = t[c].astype("Int64")
        t.to_csv(HERE.parent / "effect" / "schedule_every4.csv", index=False)


# the update-to-data curve: the same runs at several schedules (10 gradient steps every N episodes)
UTD_VARIANTS = {"ref-qaug-decoded-binary": "q_augmentation (decoded)", "ref-baseline": "baseline"}


def write_generator_v2(curves: list) -> None:
    """effect/generator_v2.csv and generator_v2.png: the runs on generator-v2 data (per_seed.csv's
    columns plus the schedule and the run's last step), beside the v1 Baseline of the same schedule."""
    from neuroloop_nodes.experiments.stats import steps_to

    rows, runs = [], []
    for df in curves:
        v = df["variant"].iloc[0]
        if v not in GENERATOR_V2:
            continue
        cond, labels, schedule = GENERATOR_V2[v]
        df = df.sort_values("env_steps")
        x, y = df["env_steps"].to_numpy(float), df["success_rate"].to_numpy(float)
        s5, s9 = steps_to(x, y, 0.5), steps_to(x, y, 0.9)
        rows.append({"condition": cond, "labels": labels, "seed": int(df["seed"].iloc[0]), "schedule": schedule,
                     "steps_to_0.5": None if np.isnan(s5) else int(round(s5)),
                     "steps_to_0.9": None if np.isnan(s9) else int(round(s9)),
                     "final_success": float(y[-1]), "last_step": int(x[-1]), "max_success": float(y.max())})
        runs.append((v, int(df["seed"].iloc[0]), x, y))
    if not rows:
        return
    t = pd.DataFrame(rows).sort_values(["schedule", "condition", "seed"])
    for c in ("steps_to_0.5", "steps_to_0.9"):
        t[c] = t[c].astype("Int64")
    out = HERE.parent / "effect"
    t.to_csv(out / "generator_v2.csv", index=False)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.2))
    for v, seed, x, y in runs:
        ax.plot(x / 1e3, y, lw=1.3, label=f"{v} s{seed}")
    for df in curves:  # the v1 Baseline at the paper schedule, for comparison
        if df["variant"].iloc[0] == "ref-baseline":
            g = df.sort_values("env_steps")
            ax.plot(g["env_steps"] / 1e3, g["success_rate"], lw=0.9, ls="--", color="grey",
                    label=f"v1 data: ref-baseline s{int(g['seed'].iloc[0])}")
    ax.axvspan(400, 600, color="tab:green", alpha=0.08, label="target: Baseline to 0.5 in 400-600k")
    ax.axhline(0.5, color="k", lw=0.6, ls=":")
    _save_curves(fig, ax, "Baseline on generator-v2 data (519 mixed episodes) vs v1 (324 bimodal)",
                 out / "generator_v2.png")


# Wall time to 0.9 on the default data (generator v2, calibrated-LDA Q-Aug and Baseline, paper schedule).
# variant -> (condition, how it ran).
WALLTIME = {"v2A-baseline": ("baseline", "sequential, 1 core (a second run on the other core)"),
            "v2A-qaug-decoded-cal": ("q_augmentation (decoded)", "sequential, 1 core (a second run on the other core)"),
            "v2A-all-decoded-cal": ("all (decoded)", "sequential, 1 core (a second run on the other core)"),
            "v2A-qaug-decoded-cal-2envs": ("q_augmentation (decoded)", "overlap + 2 collector envs, alone on 2 cores")}
# Runs copied before machine files were written (up to 2026-12-17) all ran on this machine.
EARLIER_MACHINE = "Intel Xeon 2.0 GHz, AVX-512"


def _this_machine() -> str:
    """The CPU a live run was made on (runs/parity is local): model and its widest vector unit."""
    text = Path("/proc/cpuinfo").read_text() if Path("/proc/cpuinfo").is_file() else ""
    model = next((ln.split(":", 1)[1].strip() for ln in text.splitlines() if ln.startswith("model name")), "unknown")
    flags = next((ln.split(":", 1)[1].split() for ln in text.splitlines() if ln.startswith("flags")), [])
    unit = "AMX" if "amx_bf16" in flags else "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "SSE"
    return f"{model}, {unit}"


def write_walltime(curves: list) -> None:
    """effect/walltime.csv: per run of the default data, env steps and wall minutes (the session's clock,
    from its start; data loading before it is not counted) to 0.5 and 0.9, and the machine."""
    rows = []
    for df in curves:
        v = df["variant"].iloc[0]
        if v not in WALLTIME:
            continue
        machine = df.attrs.get("machine", EARLIER_MACHINE)
        df = df.sort_values("env_steps")
        row = {"condition": WALLTIME[v][0], "run": WALLTIME[v][1], "seed": int(df["seed"].iloc[0]),
               "machine": machine}
        for lvl in (0.5, 0.9):
            hit = df[df["success_rate"] >= lvl]
            row[f"steps_to_{lvl}"] = int(hit["env_steps"].iloc[0]) if len(hit) else None
            row[f"wall_min_to_{lvl}"] = round(float(hit["wall_s"].iloc[0]) / 60, 1) if len(hit) else None
        row["last_step"] = int(df["env_steps"].max())
        row["env_steps_per_s"] = round(float(df["env_steps"].max() / max(df["wall_s"].max(), 1e-9)))
        # the median over evaluation intervals: robust to a run paused (kill -STOP) for a benchmark, whose
        # wall clock above includes the pause
        d = df[df["env_steps"] > 0][["env_steps", "wall_s"]].diff().dropna()
        d = d[d["wall_s"] > 0]
        row["median_env_steps_per_s"] = round(float((d["env_steps"] / d["wall_s"]).median())) if len(d) else None
        rows.append(row)
    if rows:
        t = pd.DataFrame(rows).sort_values(["condition", "run", "machine", "seed"])
        for c in t.columns:
            if c.startswith("steps_to"):
                t[c] = t[c].astype("Int64")
        t.to_csv(HERE.parent / "effect" / "walltime.csv", index=False)


def write_utd(curves: list) -> None:
    """effect/utd.csv and utd.png: env steps and wall time to 0.5 and 0.9 against the gradient steps
    per env step, per run (each on one core, usually beside one other run on the second core)."""
    rows = []
    for df in curves:
        v = df["variant"].iloc[0]
        base = re.sub(r"-every\d+$", "", v)
        if base not in UTD_VARIANTS:
            continue
        df = df.sort_values("env_steps")
        every, grad = int(df["schedule_every"].iloc[0]), int(df["gradient_steps"].iloc[0])
        row = {"condition": UTD_VARIANTS[base], "seed": int(df["seed"].iloc[0]), "schedule_every": every,
               "updates_per_env_step": round(grad / (every * 50), 4), "last_step": int(df["env_steps"].max()),
               "last_wall_s": round(float(df["wall_s"].max())), "max_success": float(df["success_rate"].max())}
        for lvl in (0.5, 0.9):
            hit = df[df["success_rate"] >= lvl]
            row[f"steps_to_{lvl}"] = int(hit["env_steps"].iloc[0]) if len(hit) else None
            row[f"wall_s_to_{lvl}"] = round(float(hit["wall_s"].iloc[0])) if len(hit) else None
        rows.append(row)
    if not rows:
        return
    t = pd.DataFrame(rows).sort_values(["condition", "updates_per_env_step", "seed"])
    for c in t.columns:
        if c.startswith(("steps_to", "wall_s_to")):
            t[c] = t[c].astype("Int64")
    out = HERE.parent / "effect"
    t.to_csv(out / "utd.csv", index=False)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    colours = {"q_augmentation (decoded)": "tab:blue", "baseline": "tab:grey"}
    for ax, (what, unit, scale) in zip(axes, (("steps_to", "env steps (thousands)", 1e3),
                                              ("wall_s_to", "wall minutes (one core)", 60.0))):
        for (cond, lvl), marker in (((c, l), m) for c in colours for l, m in ((0.5, "o"), (0.9, "s"))):
            g = t[t["condition"] == cond]
            if not len(g):
                continue
            x = g["updates_per_env_step"].to_numpy(float)
            y = g[f"{what}_{lvl}"].astype("Float64").to_numpy(float, na_value=float("nan")) / scale
            jitter = 1 + 0.04 * (g["seed"].to_numpy() - 2)
            ax.scatter(x * jitter, y, color=colours[cond], marker=marker, s=22,
                       facecolors=colours[cond] if lvl == 0.9 else "none", label=f"{cond}, to {lvl}")
            # not reached: the run's end, as a lower bound
            never = pd.isna(g[f"{what}_{lvl}"]).to_numpy()
            end = (g["last_step"] if what == "steps_to" else g["last_wall_s"]).to_numpy(float) / scale
            ax.scatter((x * jitter)[never], end[never], color=colours[cond], marker="^", s=18, alpha=0.5)
            # median with "not reached" counted as later than any reached value (censored): drawn
            # only where at least half the seeds reached the level
            med = g.groupby("updates_per_env_step")[f"{what}_{lvl}"].apply(
                lambda v: np.median(v.astype("Float64").to_numpy(float, na_value=np.inf)))
            med = med.replace(np.inf, np.nan)
            ax.plot(med.index, med.to_numpy(float) / scale, color=colours[cond], marker="",
                    lw=1, ls="-" if lvl == 0.9 else ":")
        ax.set_xscale("log")
        ax.set_xlabel("gradient steps per env step (paper 0.01)")
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
    axes[0].set_title("env steps to 0.5 (open) and 0.9 (filled); ^ = not reached by then;\n"
                      "lines: median over seeds where at least half reached it", fontsize=9)
    axes[1].set_title("wall time to 0.5 / 0.9, each run on one core of this 2-core Xeon", fontsize=9)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "utd.png", dpi=120)


def write_paired(effect: list, out: Path, mapping: dict, lo: int = 200_000, hi: int = 400_000) -> None:
    """paired.csv: per seed, mean eval success over lo..hi of Baseline and of each Q-Aug label kind, their
    difference, and (last rows) the mean difference with its 95 % t interval over the seeds both reached hi;
    the same for steps to 0.5 (Q-Aug minus Baseline, negative = earlier) where both reached it."""
    from neuroloop_nodes.experiments.stats import steps_to, t_ci

    def to_half(df):
        df = df.sort_values("env_steps")
        s = steps_to(df["env_steps"].to_numpy(), df["success_rate"].to_numpy(), 0.5)
        return None if s is None or pd.isna(s) else float(s)

    def window_mean(df):
        df = df[(df["env_steps"] >= lo) & (df["env_steps"] <= hi)]
        return float(df["success_rate"].mean()) if df["env_steps"].max() >= hi else None

    base = {seed: (window_mean(df), to_half(df)) for v, seed, df in effect if mapping[v][0] == "baseline"}
    rows = []
    for v, seed, df in effect:
        cond, labels = mapping[v]
        if cond != "q_augmentation" or seed not in base:
            continue
        q, b = window_mean(df), base[seed][0]
        qs, bs = to_half(df), base[seed][1]
        if (q is None or b is None) and (qs is None or bs is None):
            continue
        rows.append({"labels": labels, "seed": seed, "baseline": None if b is None else round(b, 4),
                     "q_augmentation": None if q is None else round(q, 4),
                     "difference": None if q is None or b is None else round(q - b, 4),
                     "baseline_steps_to_0.5": bs, "q_augmentation_steps_to_0.5": qs,
                     "steps_to_0.5_difference": None if qs is None or bs is None else round(qs - bs)})
    cols = ["labels", "seed", "baseline", "q_augmentation", "difference", "baseline_steps_to_0.5",
            "q_augmentation_steps_to_0.5", "steps_to_0.5_difference"]
    t = pd.DataFrame(rows, columns=cols)
    summary = []
    for labels, g in t.groupby("labels"):
        row = {"labels": labels, "seed": f"mean of {len(g)}"}
        for col, fmt in (("difference", "{:+.3f}"), ("steps_to_0.5_difference", "{:+,.0f}")):
            d = g[col].dropna().to_numpy(float)
            if len(d) == 0:
                continue
            m, h = t_ci(d)
            row[col] = (f"{fmt.format(m)} (95 % t CI {fmt.format(m - h)} to {fmt.format(m + h)}, {len(d)} seeds)"
                        if len(d) > 1 else fmt.format(m))
        summary.append(row)
    out_t = pd.concat([t, pd.DataFrame(summary)])
    for c in ("baseline_steps_to_0.5", "q_augmentation_steps_to_0.5"):
        out_t[c] = pd.to_numeric(out_t[c]).round().astype("Int64")
    out_t.to_csv(out / "paired.csv", index=False)


def write_default_runs() -> None:
    """../effect/default_run/runs.csv and curves.png: the `./nl up` runs on generator-v2 data, with the
    simulated participant's online feedback applied (online_feedback_on/) and not (online_feedback_off/).
    nl_up_wall_s.csv holds each run's wall time from the command to the report page, as the shell measured
    it (not in the run's own files)."""
    import yaml

    base = HERE.parent / "effect" / "default_run"
    wall = pd.read_csv(base / "nl_up_wall_s.csv").set_index("run")["nl_up_wall_s"] if \
        (base / "nl_up_wall_s.csv").is_file() else pd.Series(dtype=float)
    rows, curves = [], []
    for arm in ("online_feedback_off", "online_feedback_on"):
        for d in sorted((base / arm).glob("loop_*")):
            df = pd.read_csv(d / "eval.csv").sort_values("env_steps")
            params = yaml.safe_load((d / "params.yaml").read_text())
            seed = int(params["/**"]["ros__parameters"]["seed"])
            at = df.set_index("env_steps")["success_rate"]
            late = at[(at.index >= 90_000) & (at.index <= 130_000)]
            reached = df.loc[df["success_rate"] >= 0.5, "env_steps"]
            rows.append({"run": d.name, "online_feedback": arm.endswith("_on"), "seed": seed,
                         **{f"success_at_{k // 1000}k": round(float(at.get(k, np.nan)), 2)
                            for k in (90_000, 100_000, 110_000, 120_000, 130_000)},
                         "mean_90k_130k": round(float(late.mean()), 3),
                         "first_step_at_0.5": int(reached.iloc[0]) if len(reached) else None,
                         "learner_wall_s": round(float(df["wall_s"].iloc[-1]), 1),
                         "nl_up_wall_s": wall.get(d.name, np.nan)})
            curves.append((arm, seed, df))
    if not rows:
        return
    table = pd.DataFrame(rows)
    table["first_step_at_0.5"] = table["first_step_at_0.5"].astype("Int64")
    table.to_csv(base / "runs.csv", index=False)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for arm, seed, df in curves:
        on = arm.endswith("_on")
        ax.plot(df["env_steps"] / 1e3, df["success_rate"], color="tab:red" if on else "tab:blue",
                ls="--" if on else "-", lw=1.4, label=f"online feedback {'on' if on else 'off'}, seed {seed}")
    ax.axhline(0.5, color="grey", lw=0.8, ls=":")
    _save_curves(fig, ax, "./nl up on generator-v2 data (Q-Augmentation, calibrated decoder, every 4 episodes)",
                 base / "curves.png")


if __name__ == "__main__":
    main()
