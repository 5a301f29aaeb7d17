"""Command line: generate a synthetic dataset, train and evaluate decoders.

    python -m neuroloop_nodes.decoders.decoder_cli generate OUT [--small] [--preset v1] [--set KEY=VALUE] [--label-strength X] [--seed N] [--workers N]
        (every dataset setting is an option: generate --help)
    python -m neuroloop_nodes.decoders.decoder_cli evaluate DATASET [--task passive|active|pooled] [--scheme lopo|episode]
        [--fitting in_sample crossfit calibrated]   (lopo: one table per fitting mode, per participant)
    python -m neuroloop_nodes.decoders.decoder_cli train DATASET --granularity binary --out artifacts/binary_passive
    python -m neuroloop_nodes.decoders.decoder_cli info DATASET|ARTIFACT
    python -m neuroloop_nodes.decoders.decoder_cli inspect ARTIFACT

Each subcommand is also a console-script-ready function: ``generate_main``,
``evaluate_main``, ``train_main``; ``main`` dispatches the subcommands.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import yaml

from neuroloop_nodes.configbase import ConfigError, add_config_options, config_from_options
from neuroloop_nodes.decoders.artifact import ArtifactError


def _single_thread() -> None:
    # 2 shared cores: BLAS threads only add contention for these small MLPs
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")


def _cmd_generate(a) -> int:
    # lazy: data.synthetic loads scipy and pandas; importing this module does not
    from neuroloop_nodes.data.synthetic import SyntheticConfig, generate_dataset

    kw = {f: getattr(a, f) for f in SyntheticConfig.__dataclass_fields__ if getattr(a, f, None) is not None}
    for item in a.set or []:
        key, sep, value = item.partition("=")
        if not sep or key not in SyntheticConfig.__dataclass_fields__:
            print(f"error: --set {item!r}: expected KEY=VALUE with KEY one of "
                  f"{sorted(SyntheticConfig.__dataclass_fields__)}", file=sys.stderr)
            return 2

        kw[key] = yaml.safe_load(value)  # numbers and words as YAML reads them
    presets = {"default": SyntheticConfig, "v1": SyntheticConfig.v1, "v3": SyntheticConfig.v3}
    base = SyntheticConfig.small(**({"response": "causal"} if a.preset == "v3" else {})) if a.small \
        else presets[a.preset]()

    try:
        cfg = SyntheticConfig.from_dict({**base.to_dict(), **kw}, where="generate --set")
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if a.workers < 0:
        print(f"error: --workers must be >= 0 (0: one per core), got {a.workers}", file=sys.stderr)
        return 2
    meta = generate_dataset(a.out, cfg, progress=not a.quiet, workers=a.workers or None)
    print(f"wrote SYNTHETIC dataset to {a.out}: {cfg.n_passive} passive + {cfg.n_active} active sessions, "
          f"{meta['env_steps']} env steps in {meta['total_seconds']:.1f} s "
          f"({meta['env_steps'] / max(meta['rollout_seconds'], 1e-9):.0f} steps/s rollout); "
          f"ternary thresholds {json.dumps({k: round(v, 1) for k, v in meta['ternary_thresholds'].items()})}")
    return 0


def _load(a):
    # lazy: data.loader loads pandas and numpy; importing this module does not
    from neuroloop_nodes.data.loader import load_dataset

    ds = load_dataset(a.dataset, a.task)
    if not a.quiet:
        print(ds.report())
    if not ds.sessions:
        print(f"error: no valid {a.task} sessions in {a.dataset}", file=sys.stderr)
        raise SystemExit(2)
    return ds


def _normaliser(a):
    # lazy: data.features loads pandas and numpy; importing this module does not
    from neuroloop_nodes.data.features import NormaliserSpec

    return NormaliserSpec(a.normaliser)


def _check_groups(ds, ws, scheme: str, dataset: str) -> None:
    """Exit 2 with what is missing when the windows cannot be cross-validated (fewer than 2 groups)."""
    # numpy only here: importing this module stays numpy-free
    import numpy as np

    if scheme == "lopo":
        groups, what = sorted(set(ws.participant.tolist())), "participants"
    else:
        groups = sorted(set(np.char.add(ws.session.astype(str), np.char.add("#", ws.episode.astype(str))).tolist()))
        what = "episodes"
    if len(groups) >= 2:
        return
    have = {str(k) for k in ws.session.tolist()}
    empty = [s.key for s in ds.sessions if s.key not in have]
    counts = ", ".join(f"{g}: {int((ws.participant == g).sum())} windows" for g in sorted(set(ws.participant.tolist())))
    print(f"error: {scheme} cross-validation needs windows from at least 2 {what}; {dataset} gives "
          f"{len(groups)} ({counts or 'no labelled windows at all'})"
          + (f"; sessions with no labelled windows: {', '.join(empty)} (shorter than one window or unlabelled)"
             if empty else ""), file=sys.stderr)
    raise SystemExit(2)


def _recordings(a):
    """(windows, recordings) of ``--recordings``; exit 2 naming the file or field at fault."""
    # lazy: the readers load MNE, pyxdf and h5py; importing this module does not
    from neuroloop_nodes.data.errors import RecordingError
    from neuroloop_nodes.decoders.recording_sessions import recording_session_windows

    if a.dataset:
        print(f"error: give a dataset ({a.dataset}) or --recordings, not both", file=sys.stderr)
        raise SystemExit(2)
    try:
        ws, recs = recording_session_windows(a.recordings, a.granularity[0], a.recording, a.stride, _normaliser(a),
                                             log=(lambda text: None) if a.quiet else print)
    except RecordingError as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    if len(a.granularity) > 1:
        print(f"note: --recordings labels one granularity; using {a.granularity[0]}", file=sys.stderr)
        a.granularity = a.granularity[:1]
    scheme = a.scheme or "loso"
    groups = sorted(set((ws.session if scheme == "loso" else ws.participant).astype(str).tolist()))
    if scheme != "episode" and len(groups) < 2:
        print(f"error: {scheme} cross-validation needs at least 2 {'sessions' if scheme == 'loso' else 'participants'} "
              f"with labelled windows; the recordings give {groups}", file=sys.stderr)
        raise SystemExit(2)
    return ws, recs, scheme


def _cmd_evaluate_recordings(a) -> int:
    # lazy: decoders.evaluation loads sklearn and scipy; importing this module does not
    from neuroloop_nodes.decoders.evaluation import cross_validate

    ws, recs, scheme = _recordings(a)
    g = a.granularity[0]
    r = cross_validate(ws, g, scheme, decoder=a.decoder, progress=not a.quiet)
    key = "r2" if g == "continuous" else "f1_macro"
    print(f"\n{len(recs)} recordings | {a.decoder} | {scheme} CV | {g} | montage {list(ws.spec.channels)} | "
          f"{len(ws)} labelled windows, {len(set(ws.participant))} participants")
    print(f"{'held out':<28}{key:>10}{'balAcc':>8}{'n':>7}")
    for f in r.folds:
        print(f"{f['group']:<28}{f.get(key, float('nan')):>10.3f}{f.get('balanced_accuracy', float('nan')):>8.3f}"
              f"{f.get('n', 0):>7}")
    p = r.pooled
    print(f"{'pooled':<28}{p.get(key, float('nan')):>10.3f}{p.get('balanced_accuracy', float('nan')):>8.3f}"
          f"{p.get('n', 0):>7}")
    if a.json:
        Path(a.json).write_text(json.dumps({g: {"pooled": p, "folds": r.folds, "scheme": scheme}}, indent=2))
    return 0


def _cmd_evaluate(a) -> int:
    # lazy: decoders.evaluation loads sklearn and scipy; importing this module does not
    from neuroloop_nodes.decoders.evaluation import cross_validate, dataset_windows

    if a.recordings:
        return _cmd_evaluate_recordings(a)
    _need_dataset(a)
    a.scheme = a.scheme or "lopo"
    ds = _load(a)
    ws = dataset_windows(ds, stride=a.stride, normaliser=_normaliser(a))
    _check_groups(ds, ws, a.scheme, a.dataset)
    if a.scheme == "lopo":
        return _evaluate_fitting(a, ds, ws)
    rows = []
    for g in a.granularity:
        t0 = time.perf_counter()
        r = cross_validate(ws, g, a.scheme, decoder=a.decoder, progress=not a.quiet)
        rows.append((g, r, time.perf_counter() - t0))
    print(f"\n{a.task} | {a.scheme} CV | {len(ws)} windows, {len(set(ws.participant))} participants"
          f"{' | SYNTHETIC data' if ds.synthetic else ''}")
    print(f"{'granularity':<12}{'macroF1':>9}{'F1(1)':>8}{'balAcc':>8}{'R2':>8}{'MAE':>7}{'chanceF1':>10}"
          f"{'foldF1':>8}{'time s':>8}")
    out = {}
    for g, r, dt in rows:
        p = r.pooled
        f = lambda k: f"{p[k]:.3f}" if k in p else "-"  # noqa: E731
        print(f"{g:<12}{f('f1_macro'):>9}{f('f1_class1'):>8}{f('balanced_accuracy'):>8}{f('r2'):>8}{f('mae'):>7}"
              f"{f('chance_f1_macro'):>10}{r.fold_mean('f1_macro') if g != 'continuous' else r.fold_mean('r2'):>8.3f}"
              f"{dt:>8.1f}")
        out[g] = {"pooled": p, "folds": r.folds}
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=2))
    return 0


def _evaluate_fitting(a, ds, ws) -> int:
    """One table per fitting mode: per participant macro-F1 / R2 on the windows that mode scores."""
    # lazy: decoders.crossfit loads sklearn and scipy; importing this module does not
    from neuroloop_nodes.decoders.crossfit import evaluate_fitting
    # lazy: types loads numpy; importing this module does not
    from neuroloop_nodes.types import Granularity

    out = {}
    for mode in a.fitting:
        res = {g: evaluate_fitting(ws, g, mode, a.calibration_fraction, decoder=a.decoder, progress=not a.quiet) for g in a.granularity}
        out[mode] = res
        print(f"\n{a.task} | {a.decoder} | fitting {mode}{' (leaky: replication only)' if mode == 'in_sample' else ''}"
              f"{f' (calibration: first {a.calibration_fraction:.0%} of each session)' if mode == 'calibrated' else ''}"
              f" | {len(ws)} windows, {len(set(ws.participant))} participants{' | SYNTHETIC data' if ds.synthetic else ''}")
        head = "".join(f"{g[:4] + (' R2' if g == 'continuous' else ' macroF1'):>15}" for g in a.granularity)
        print(f"{'participant':<12}{head}")
        pids = sorted({p for r in res.values() for p in r["participants"]})
        key = lambda g: "r2" if g == Granularity.CONTINUOUS else "f1_macro"  # noqa: E731
        for pid in pids + ["pooled", "min"]:
            cells = []
            for g in a.granularity:
                r = res[g]
                if pid == "pooled":
                    v = r["pooled"][key(g)]
                elif pid == "min":
                    v = min(m[key(g)] for m in r["participants"].values())
                else:
                    v = r["participants"].get(pid, {}).get(key(g), float("nan"))
                cells.append(f"{v:>15.3f}")
            print(f"{pid:<12}{''.join(cells)}")
        bal = "  ".join(f"{g} {res[g]['pooled']['balanced_accuracy']:.3f}" for g in a.granularity if g != Granularity.CONTINUOUS)
        if bal:
            print(f"{'balAcc':<12}{bal}")
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=2, default=str))
    return 0


def _cmd_train(a) -> int:
    # lazy: decoders.evaluation loads sklearn and scipy; importing this module does not
    from neuroloop_nodes.decoders.evaluation import cross_validate, dataset_windows
    # lazy: decoders.registry loads numpy; importing this module does not
    from neuroloop_nodes.decoders.registry import create

    if a.recordings:
        return _train_recordings(a)
    _need_dataset(a)
    a.scheme = a.scheme or "lopo"
    if a.scheme == "loso":
        print("error: --scheme loso is for --recordings (a dataset's sessions are its participants')", file=sys.stderr)
        return 2
    if a.bundle:
        print("error: --bundle is for --recordings; ./nl up's prepare step trains a dataset's bundle", file=sys.stderr)
        return 2
    ds = _load(a)
    ws = dataset_windows(ds, stride=a.stride, normaliser=_normaliser(a))
    _check_groups(ds, ws, a.scheme, a.dataset)
    g = a.granularity[0]
    r = cross_validate(ws, g, a.scheme, decoder=a.decoder, progress=not a.quiet)
    dec = create(a.decoder, granularity=g, normaliser=_normaliser(a))  # recorded: the node normalises the same way
    dec.fit(ws.features, ws.labels[g], groups=ws.participant)
    dec.metrics = {f"{a.scheme}_cv": r.pooled}
    dec.trained_on = sorted(set(ws.participant.tolist()))
    path = dec.save(a.out, extra={"dataset": str(ds.root), "task": a.task, "synthetic_data": ds.synthetic})
    print(f"saved {g} decoder to {path} (+ .json); {a.scheme} CV: {json.dumps(r.pooled)}")
    return 0


def _need_dataset(a) -> None:
    if not a.dataset:
        print(f"error: {a.cmd} needs a dataset directory (fNIRS2RL layout) or --recordings FILE ...", file=sys.stderr)
        raise SystemExit(2)


def _train_recordings(a) -> int:
    """A decoder (or, with --bundle, a per-participant calibrated bundle) from a lab's recordings."""
    # lazy: these load sklearn and scipy; importing this module does not
    from neuroloop_nodes.decoders.evaluation import cross_validate
    from neuroloop_nodes.decoders.per_participant import PerParticipantDecoder
    from neuroloop_nodes.decoders.recording_sessions import artifact_extra
    from neuroloop_nodes.decoders.registry import create

    ws, recs, scheme = _recordings(a)
    g = a.granularity[0]
    r = cross_validate(ws, g, scheme, decoder=a.decoder, progress=not a.quiet)
    extra = artifact_extra(ws, recs, a.recording)
    if a.bundle:
        try:
            dec = PerParticipantDecoder.fit_bundle(ws, g, "calibrated", a.decoder, progress=not a.quiet)
        except ValueError as exc:
            print(f"error: --bundle: {exc}", file=sys.stderr)
            return 2
    else:
        dec = create(a.decoder, granularity=g, normaliser=_normaliser(a), feature_spec=ws.spec)
        dec.fit(ws.features, ws.labels[g], groups=ws.participant)
        dec.trained_on = sorted(set(ws.participant.tolist()))
    dec.metrics = {f"{scheme}_cv": r.pooled}
    path = dec.save(a.out, extra=extra)
    key = "r2" if g == "continuous" else "f1_macro"
    print(f"saved {g} {'per-participant bundle' if a.bundle else a.decoder + ' decoder'} to {path} (+ .json): montage "
          f"{list(ws.spec.channels)}, unit {extra['input_unit'] or 'not recorded'}, {len(ws)} windows of "
          f"{len(recs)} recordings; {scheme} CV {key} {r.pooled.get(key, float('nan')):.3f}")
    return 0


def _sections(a) -> None:
    """The generated options as their sections (a bad value exits 2 naming the option): the job's
    fields onto ``a``, the recordings' as ``a.recording``."""
    # numpy-backed (types): imported after main set the BLAS thread count, as in build_parser
    from neuroloop_nodes.decoders.job_config import DecoderJobConfig, RecordingLabelsConfig

    try:
        job = config_from_options(a, DecoderJobConfig)
        a.recording = config_from_options(a, RecordingLabelsConfig) if a.cmd != "info" else None
    except ConfigError as exc:
        print(f"error: decoders {a.cmd}: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    for k, v in job.to_dict().items():
        setattr(a, k, v)


def _is_artifact(path: str) -> bool:
    p = Path(path)
    if p.is_dir():
        return False
    return p.suffix in (".json", ".skops") or p.with_suffix(".json").is_file() or p.with_suffix(".skops").is_file()


def _cmd_info(a) -> int:
    if _is_artifact(a.dataset):
        return _inspect(a.dataset)
    # lazy: data.loader loads pandas and numpy; importing this module does not
    from neuroloop_nodes.data.loader import DataFormatError, load_dataset

    code = 0
    try:
        _load(a)
    except SystemExit as exc:  # no valid session of this task: said; the other task's are named below
        code = exc.code if isinstance(exc.code, int) else 2
    for other in [t for t in ("passive", "active") if a.task not in ("pooled", t)]:
        try:  # the other task's sessions are named, not filtered out without a word
            n = len(load_dataset(a.dataset, other).sessions)
        except (DataFormatError, OSError):
            continue
        if n:
            print(f"note: {a.dataset} also holds {n} {other} session(s), not listed above "
                  f"(--task {other} or --task pooled lists them)")
    return code


def _inspect(path: str) -> int:
    """What a decoder artifact holds, and whether this build can load it (exit 2 if not, with the reason)."""
    # lazy: data.features loads pandas and numpy; importing this module does not
    from neuroloop_nodes.data.features import DEFAULT_SPEC
    # lazy: decoders.registry loads numpy; importing this module does not
    from neuroloop_nodes.decoders import registry

    meta_path, model_path = registry.artifact_paths(path)
    size = lambda q: f"{q.stat().st_size} bytes" if q.exists() else "MISSING"  # noqa: E731
    print(f"artifact:      {meta_path.with_suffix('')}")
    print(f"files:         {meta_path.name} ({size(meta_path)}), {model_path.name} ({size(model_path)})")
    try:
        _, meta = registry.read_artifact_meta(path)
    except (OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    spec = meta.get("feature_spec") or {}
    print(f"decoder:       {meta.get('decoder')} ({meta.get('granularity')}), artifact version "
          f"{meta.get('artifact_version', '?')}")
    same = meta.get("feature_spec_id") == DEFAULT_SPEC.spec_id
    print(f"feature spec:  {meta.get('feature_spec_id')} ({len(spec.get('channels', []))} channels x "
          f"{len(spec.get('stats', []))} stats, {spec.get('window_samples')} samples at {spec.get('sample_rate_hz')} Hz); "
          f"{'matches this build' if same else 'this build computes ' + DEFAULT_SPEC.spec_id}")
    if "config" in meta:
        print(f"config:        {json.dumps(meta['config'], sort_keys=True)}")
    trained = meta.get("trained_on") or []
    print(f"trained on:    {len(trained)} participant(s){': ' + ', '.join(map(str, trained)) if trained else ''}")
    for k in ("dataset", "task", "synthetic_data"):
        if k in meta:
            print(f"{k + ':':<15}{meta[k]}")
    for name, m in (meta.get("metrics") or {}).items():
        shown = {k: round(v, 3) if isinstance(v, float) else v for k, v in (m.items() if isinstance(m, dict) else [])}
        print(f"metrics {name}: {json.dumps(shown) if shown else m}")
    if meta.get("versions"):
        print(f"versions:      {', '.join(f'{k} {v}' for k, v in meta['versions'].items())}")
    try:
        dec = registry.load_artifact(path)
    except (OSError, KeyError, ValueError) as exc:
        print("loads:         NO", flush=True)
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"loads:         yes ({type(dec).__name__}, {dec.granularity.value})")
    return 0


def _cmd_inspect(a) -> int:
    return _inspect(a.artifact)


def _cmd_convert(a) -> int:
    # lazy: decoders.legacy loads numpy; importing this module does not
    from neuroloop_nodes.decoders.legacy import convert_legacy

    if not a.trust_pickle:
        print(f"error: converting {a.artifact} unpickles its .joblib, which runs any code the file names; "
              "only for a file you trust, with --trust-pickle", file=sys.stderr)
        return 2
    try:
        out = convert_legacy(a.artifact)
    except (ArtifactError, OSError, KeyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out}; the .joblib is no longer read (delete it when you like)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    # imported here, as everything numpy-backed is in this CLI: main sets the BLAS thread count first
    from neuroloop_nodes.decoders.job_config import DecoderJobConfig, RecordingLabelsConfig
    from neuroloop_nodes.types import GRANULARITIES, Granularity
    # lazy: data.synthetic loads scipy and pandas; importing this module does not
    from neuroloop_nodes.data.synthetic import SyntheticConfig

    p = argparse.ArgumentParser(prog="neuroloop-decoders", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    gp = sub.add_parser("generate", help="write a SYNTHETIC dataset in the fNIRS2RL layout")
    gp.add_argument("out")
    gp.add_argument("--small", action="store_true", help="3+3 participants, ~1 min each (tests)")
    gp.add_argument("--preset", choices=["default", "v1", "v3"], default="default",
                    help="v1: the generator before the mixed passive policy (early committed results); "
                         "v3: the causal response (data/causal.py), v2's robot episodes")
    gp.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="any SyntheticConfig field, e.g. --set suboptimal_share=0.4 (repeatable)")
    # every field of the dataset's settings as its own option, over the preset's value where given
    add_config_options(gp, SyntheticConfig, "dataset settings (over the --preset's)")
    gp.add_argument("--workers", type=int, default=0,
                    help="processes for the sessions (0: one per core); the files are the same for any number")
    gp.set_defaults(func=_cmd_generate)
    ip = sub.add_parser("inspect", help="what a decoder artifact holds and whether it loads")
    ip.add_argument("artifact", help="artifact path (with or without .skops/.json)")
    ip.set_defaults(func=_cmd_inspect)
    cp = sub.add_parser("convert", help="turn an artifact's .joblib (earlier versions) into the .skops that loads safely")
    cp.add_argument("artifact", help="artifact path without suffix")
    cp.add_argument("--trust-pickle", action="store_true", help="you trust the file: it is unpickled once, to convert it")
    cp.set_defaults(func=_cmd_convert)
    for name, func, helptext in (("evaluate", _cmd_evaluate, "grouped CV metrics table"),
                                 ("train", _cmd_train, "train on all data, save an artifact"),
                                 ("info", _cmd_info, "load and report a dataset (or inspect an artifact)")):
        sp = sub.add_parser(name, help=helptext)
        sp.add_argument("dataset", nargs="?" if name != "info" else None,
                        help="a dataset directory (fNIRS2RL layout)" + (" (or --recordings)" if name != "info" else ""))
        # the section's fields are the options: one default each, checked by the section (main)
        add_config_options(sp, DecoderJobConfig, "windows, decoder, cross-validation",
                           skip=() if name == "evaluate" else ("calibration_fraction",))
        if name != "info":
            sp.add_argument("--recordings", nargs="+", metavar="FILE",
                            help="a lab's own calibration sessions instead of a dataset: SNIRF or XDF files, one "
                                 "session each (decoders/recording_sessions.py)")
            add_config_options(sp, RecordingLabelsConfig, "recordings")
        sp.add_argument("--granularity", nargs="+", choices=GRANULARITIES,
                        default=list(GRANULARITIES) if name != "train" else [Granularity.BINARY.value])
        sp.add_argument("--json", help="(evaluate) also write metrics as JSON here")
        if name == "evaluate":
            sp.add_argument("--fitting", nargs="+", choices=["in_sample", "crossfit", "calibrated"],
                            default=["in_sample", "crossfit", "calibrated"], help="(lopo) fitting modes to report")
        if name == "train":
            sp.add_argument("--out", required=True, help="artifact path without suffix")
            sp.add_argument("--bundle", action="store_true",
                            help="a per-participant calibrated bundle of --decoder members (what ./nl up trains) "
                                 "instead of one decoder for everyone")
        sp.set_defaults(func=func)
    for sp in sub.choices.values():
        sp.add_argument("-q", "--quiet", action="store_true")
    return p


def main(argv: list[str] | None = None) -> int:
    _single_thread()
    a = build_parser().parse_args(argv)
    # lazy: data.loader loads pandas and numpy; importing this module does not
    from neuroloop_nodes.data.loader import DataFormatError

    try:
        if a.cmd in ("evaluate", "train", "info"):
            _sections(a)
        return a.func(a)
    except DataFormatError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except SystemExit as exc:  # a subcommand's clear error (already printed): its exit code
        return exc.code if isinstance(exc.code, int) else 2
    except KeyboardInterrupt:  # an artifact is written whole at the end (decoders/artifact.py), so nothing half-made
        print(f"stopped (Ctrl-C): {a.cmd} did not finish; no artifact written", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
