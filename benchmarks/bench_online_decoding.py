"""Online decoding as the measured quantity: how well decoded windows follow the robot's true action error.

    .venv/bin/python benchmarks/bench_online_decoding.py --dataset DIR [--artifact BUNDLE] \
        [--participants 005,001,003,008,012] [--episodes 200] [--delays 5,6,7] [--csv OUT] [--json OUT]

A session here is what the closed loop (loop/feedback.py) shows a decoder: generator v3's causal
participant (sources/participant.py) watching robot episodes and sending a window every 10 steps,
each window attributed to the step ``delay`` seconds before its end (closed_loop.haemodynamic_delay_s, the credit
rule's delay). The robot episodes are the scripted expert with a per-episode amount of action noise
and random actions (sigma ~ U(0, 1.2), P(random) ~ U(0, 0.5)), so the action error spans its range;
the episodes and the participant's noise use seeds no decoder was fitted on (sources/calibration.py
``calibration_episodes``: calibration seed 1, held-out seed 2).

Decoders, each scored on the same held-out session per participant and delay:
  bundle        the per-participant calibrated-LDA bundle ``./nl up`` and the sweeps fit on the
                recorded passive sessions (``--artifact``; fitted here from the dataset when absent);
  watch         the member ``./nl decoders calibrate`` fits (sources/calibration.py): ridge on a
                calibration session of the same participant watching other robot episodes (another
                seed), labelled by the action error the robot made: the decoder a lab gets from a
                calibration block, trained at the delay it is scored at.
  watch lagK    sequence decoding, a candidate (not yet a registry entry): ridge on the same
                calibration session with each window's features beside those of the K windows before
                it in its episode (causal: no added delay; ``--lags``, default 3).
Figures: Pearson r of the decoded error against the true error over windows ("online window r"),
and the balanced accuracy of the decoded error split at its session median against the true error
split at its own (above / below the middle: a two-class reading of the same estimate). Pooled rows
pool the windows of every participant. The dataset's leave-one-session-out figures are the
decoders README's (``loso_macro_f1`` is filled from its JSON where one names the decoder).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "neuroloop_nodes"))

import numpy as np  # noqa: E402

from machine import describe, machine_info, write_json  # noqa: E402

COLUMNS = ["participant", "decoder", "fitting", "delay_s", "windows", "online_window_r", "online_balanced_accuracy",
           "loso_macro_f1", "machine"]


def session(ctx, pid: str, episodes: list, seed: int, delay: float):
    """(windows' features, true error, episode ids) of participant ``pid`` watching ``episodes``
    (sources/calibration.py)."""
    from neuroloop_nodes.sources.calibration import watch_windows

    ws = watch_windows(ctx["marker"], ctx["demos"], ctx["windows"], pid, episodes, seed, delay)
    return (np.stack([w.features for w in ws]), np.array([w.labels["continuous"] for w in ws], np.float64),
            np.array([w.episode_id for w in ws]))


def scores(decoded: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    from sklearn.metrics import balanced_accuracy_score

    ok = np.isfinite(decoded) & np.isfinite(truth)
    d, t = decoded[ok], truth[ok]
    r = float(np.corrcoef(d, t)[0, 1]) if ok.sum() > 2 and d.std() > 0 and t.std() > 0 else float("nan")
    return r, float(balanced_accuracy_score(t > np.median(t), d > np.median(d)))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dataset", required=True, help="a generator-v3 dataset (./nl decoders generate DIR --preset v3)")
    ap.add_argument("--artifact", help="the per-participant bundle (default: fit it from the dataset here)")
    ap.add_argument("--participants", default="005,001,003,008,012")
    ap.add_argument("--episodes", type=int, default=200, help="robot episodes of each held-out session")
    ap.add_argument("--calibration-episodes", type=int, default=200)
    ap.add_argument("--delays", default="5,6,7", help="delay_s values (s) a window is attributed at")
    ap.add_argument("--lags", type=int, default=3, help="the sequence candidate: windows before each in its episode")
    ap.add_argument("--csv", help="write the table here (docs/results/decoders/online.csv)")
    ap.add_argument("--json", help="write the figures here too")
    a = ap.parse_args()

    from neuroloop_nodes.agent.cpu import cpu_model
    from neuroloop_nodes.data.demonstrations import load_demonstrations
    from neuroloop_nodes.data.loader import SYNTHETIC_MARKER, load_dataset
    from neuroloop_nodes.decoders.evaluation import dataset_windows
    from neuroloop_nodes.decoders.lda import LDAConfig, LDADecoder
    from neuroloop_nodes.decoders.training import train_per_participant
    from neuroloop_nodes.decoders.registry import load_artifact
    from neuroloop_nodes.decoders.sequence import fit_ridge, stack_lags
    from neuroloop_nodes.sim.fetch import make_env
    from neuroloop_nodes.sources.calibration import calibration_episodes

    info = machine_info()
    print(describe(info))
    marker_path = Path(a.dataset) / SYNTHETIC_MARKER
    if not marker_path.is_file():
        raise SystemExit(f"error: --dataset {a.dataset}: no {SYNTHETIC_MARKER}; the causal participant needs "
                         "a generator-v3 dataset (./nl decoders generate DIR --preset v3)")
    marker = json.loads(marker_path.read_text())
    if marker.get("generator") != 3 or "physiology" not in marker:
        raise SystemExit(f"error: --dataset {a.dataset}: {SYNTHETIC_MARKER} is not of generator v3; the causal "
                         "participant needs a generator-v3 dataset (./nl decoders generate DIR --preset v3)")
    ctx = {"marker": marker, "demos": load_demonstrations(a.dataset, "passive"),
           "windows": dataset_windows(load_dataset(a.dataset, "passive"), stride=5)}
    artifact = a.artifact
    if not artifact:
        artifact = str(Path(os.environ.get("TMPDIR", "/tmp")) / "bench_online_bundle")
        train_per_participant(a.dataset, "passive", "continuous", "calibrated", artifact, 0.3, member_decoder="lda")
    bundle = load_artifact(artifact)
    env = make_env("FetchPickAndPlace-v4")
    t0 = time.perf_counter()
    calibration, held_out = calibration_episodes(env, a.calibration_episodes, 1), calibration_episodes(env, a.episodes, 2)
    print(f"robot episodes: {len(calibration)} calibration + {len(held_out)} held out, "
          f"{time.perf_counter() - t0:.1f} s; held-out success {np.mean([e.successes[-1] for e in held_out]):.2f}")
    machine = cpu_model()  # family, model and stepping: results compare on one CPU model
    rows, pooled = [], {}
    for delay in [float(d) for d in a.delays.split(",")]:
        for pid in a.participants.split(","):
            pid = pid.strip().zfill(3)
            x_cal, y_cal, e_cal = session(ctx, pid, calibration, 11, delay)
            x, y, e = session(ctx, pid, held_out, 22, delay)
            # the windows come after the recorded session: the bundle routes them to the calibrated member
            _, _, _, err = bundle.decode_windows(x, [pid] * len(x), [f"{pid}_RW"] * len(x), [1e12] * len(x))
            # the calibration-session decoder of ./nl decoders calibrate: the participant's own member
            watch = LDADecoder(granularity="continuous", config=LDAConfig(seed=1)).fit(x_cal, y_cal)
            # the sequence candidate: decoders/sequence.py's lagged stack and ridge
            seq = fit_ridge(stack_lags(x_cal, e_cal, a.lags), y_cal).predict(stack_lags(x, e, a.lags))
            for name, dname, fitting, d in (("bundle", "per_participant lda", "calibrated", np.asarray(err, float)),
                                            ("watch", "per_participant lda", "watch",
                                             np.asarray(watch.decode_batch(x)[3], float)),
                                            (f"watch lag{a.lags}", f"sequence ridge lag{a.lags}", "watch", seq)):
                r, bacc = scores(d, y)
                rows.append({"participant": pid, "decoder": dname, "fitting": fitting, "delay_s": delay,
                             "windows": len(y),
                             "online_window_r": r, "online_balanced_accuracy": bacc, "loso_macro_f1": float("nan"),
                             "machine": machine})
                pd_, pt = pooled.setdefault((name, dname, fitting, delay), ([], []))
                pd_.append(d)
                pt.append(y)
                print(f"delay {delay:g} s  {pid}  {name:<12} r {r:+.3f}  balanced accuracy {bacc:.3f}  ({len(y)} windows)",
                      flush=True)
    for (name, dname, fitting, delay), (ds, ts) in pooled.items():
        r, bacc = scores(np.concatenate(ds), np.concatenate(ts))
        rows.append({"participant": "pooled", "decoder": dname, "fitting": fitting, "delay_s": delay,
                     "windows": int(sum(len(t) for t in ts)), "online_window_r": r, "online_balanced_accuracy": bacc,
                     "loso_macro_f1": float("nan"), "machine": machine})
        print(f"delay {delay:g} s  pooled {name:<12} r {r:+.3f}  balanced accuracy {bacc:.3f}")
    if a.csv:
        import pandas as pd

        Path(a.csv).parent.mkdir(parents=True, exist_ok=True)
        pd.DataFrame(rows, columns=COLUMNS).round({"online_window_r": 4, "online_balanced_accuracy": 4}).to_csv(
            a.csv, index=False)
    write_json(a.json, {"machine": info, "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
