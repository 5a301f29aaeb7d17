"""Reader for the fNIRS2RL dataset layout (real or synthetic).

Layout under a dataset root (the real repository keeps it under
``Experiment/ParticipantData``; either directory may be given)::

    fNIRS/FilteredData/PID_COND_processed.csv    continuous fNIRS, 8 channels
    fNIRS/LabeledData/PID_COND_LabeledData.csv   fNIRS rows joined to task steps
    TaskData/PID_COND_MMDDYY.pickle              the robot episodes

PID is a 3-digit participant id, COND two letters (R = robot domain; W =
watch/passive, P = play/active). MMDDYY is month, day, year
(``002_FW_091424`` = 14 Sep 2024). The public dataset also names
FilteredData files ``PID_processed_COND.csv`` and adds suffixes
(``008_FW_processed_o.csv``, ``013_processed_FW_b.csv``); both spellings are
read. A file in one of the three directories whose name matches no pattern,
or whose condition is not a robot-domain one, is listed in ``skipped`` with
the reason, never dropped silently. Quirks handled here: nanosecond naive
timestamps, ``pid`` zero-padded in FilteredData but not in LabeledData,
numpy-repr array strings with embedded newlines, duplicate files for one
session (picked deterministically, the choice reported), and the per-session
offset between the fNIRS clock and the task clock (estimated, reported,
corrected). Every check raises ``DataFormatError`` naming file, row and
column; ``load_dataset`` keeps the valid sessions and lists what it skipped.
"""

from __future__ import annotations

import datetime
import hashlib
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from neuroloop_nodes.data.errors import DataFormatError
from neuroloop_nodes.data.features import CHANNELS, DEFAULT_SPEC
from neuroloop_nodes.data.taskdata import read_taskdata
from neuroloop_nodes.types import InteractionTask

SESSION_CONDITIONS = {"RW": InteractionTask.PASSIVE, "RP": InteractionTask.ACTIVE}  # a recording's condition, not the augmentation's
LABEL_COLUMNS = {"continuous": "continuous_optimal", "binary": "binary_optimal", "ternary": "discrete_optimal"}
SYNTHETIC_MARKER = "SYNTHETIC_DATASET.json"

_FILTERED_RE = re.compile(r"^(\d{3})_([A-Z]{2})_processed(.*)\.csv$")
_FILTERED_ALT_RE = re.compile(r"^(\d{3})_processed_([A-Z]{2})(.*)\.csv$")  # PID_processed_COND[suffix].csv
_LABELED_RE = re.compile(r"^(\d{3})_([A-Z]{2})_LabeledData(.*)\.csv$")
_TASK_RE = re.compile(r"^(\d{3})_([A-Z]{2})_(\d{6})(.*)\.pickle$")


def dataset_fingerprint(dataset_dir: str | Path) -> str:
    """A short id of a dataset's contents, for cache keys: a regenerated or edited dataset at the same
    path must not reuse what was decoded or trained from the old one. Hashes the synthetic marker (its
    generator configuration and seed) and every data file's relative path and size; reading every byte
    of a real dataset on each run would cost more than the caches save."""

    root = Path(dataset_dir)
    h = hashlib.sha256()
    marker = root / SYNTHETIC_MARKER
    if marker.is_file():
        h.update(marker.read_bytes())
    for f in sorted(p for p in root.rglob("*") if p.is_file() and p.suffix in (".csv", ".pickle", ".pkl")):
        h.update(f"{f.relative_to(root).as_posix()}:{f.stat().st_size}\n".encode())
    return h.hexdigest()[:12]


def parse_filtered_name(name: str) -> tuple[str, str, str] | None:
    """(pid, condition, suffix) of a FilteredData file name in either spelling, or None.

    ``PID_COND_processed[suffix].csv`` and ``PID_processed_COND[suffix].csv``
    (both occur in the public fNIRS2RL repository); the suffix is what
    follows the standard name (``_o``, ``_b``, `` (1)``), '' if nothing.
    """
    m = _FILTERED_RE.match(name) or _FILTERED_ALT_RE.match(name)
    return (m.group(1), m.group(2), m.group(3)) if m else None


def taskdata_date(name: str):
    """The recording date in a TaskData file name ``PID_COND_MMDDYY.pickle`` (a ``datetime.date``).

    MMDDYY is month, day, two-digit year: ``002_FW_091424.pickle`` is 14 Sep 2024.
    Raises ValueError naming the file when the six digits are not a valid MMDDYY date.
    """

    m = _TASK_RE.match(name)
    if not m:
        raise ValueError(f"{name}: not a TaskData file name (PID_COND_MMDDYY.pickle)")
    try:
        return datetime.datetime.strptime(m.group(3), "%m%d%y").date()
    except ValueError:
        raise ValueError(f"{name}: '{m.group(3)}' is not a valid MMDDYY date (month, day, year)") from None


@dataclass
class Session:
    """One participant x condition recording, validated and clock-reconciled.

    times are POSIX seconds on the fNIRS clock; ``clock_offset_s`` is
    fNIRS clock minus task clock (add it to a task time to get fNIRS time).
    sample_labels/sample_episode are aligned with the fNIRS rows (NaN / -1
    where the row has no labelled task step).
    """

    participant: str
    condition: str
    filtered_path: Path
    labeled_path: Path | None
    task_path: Path | None
    times: np.ndarray
    values: np.ndarray
    sample_labels: dict[str, np.ndarray]
    sample_episode: np.ndarray
    clock_offset_s: float | None
    clock_offset_method: str
    synthetic: bool = False
    notes: list[str] = field(default_factory=list)

    @property
    def task(self) -> InteractionTask:
        return SESSION_CONDITIONS[self.condition]

    @property
    def key(self) -> str:
        return f"{self.participant}_{self.condition}"


@dataclass
class Dataset:
    root: Path
    sessions: list[Session]
    skipped: list[tuple[str, str]]  # (file or session key, reason)
    notes: list[str]
    synthetic: bool

    def report(self) -> str:
        lines = [f"dataset {self.root}: {len(self.sessions)} session(s) loaded"
                 + (" [SYNTHETIC]" if self.synthetic else "")]
        for s in self.sessions:
            off = "n/a" if s.clock_offset_s is None else f"{s.clock_offset_s:+.2f} s ({s.clock_offset_method})"
            lines.append(f"  {s.key}: {len(s.times)} fNIRS rows, clock offset fNIRS-task {off}")
        for what, why in self.skipped:
            lines.append(f"  skipped {what}: {why}")
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def resolve_root(path: str | Path) -> Path:
    """The directory holding fNIRS/ and TaskData/ (accepts the repo's Experiment/ParticipantData parents)."""
    p = Path(path)
    for cand in (p, p / "ParticipantData", p / "Experiment" / "ParticipantData"):
        if (cand / "fNIRS").is_dir() or (cand / "TaskData").is_dir():
            return cand
    raise DataFormatError(p, "not an fNIRS2RL dataset: no fNIRS/ or TaskData/ directory found")


def pick_file(paths: list[Path], kind: str, notes: list[str], prefer_date: str | None = None) -> Path:
    """Deterministic choice among duplicate files for one session.

    Rule: a file without a suffix after the standard name wins (``x.csv``
    over ``x (1).csv``); among TaskData pickles, one whose MMDDYY matches the
    fNIRS recording date wins; otherwise the lexicographically last name
    (the most recent re-export). The choice is recorded in ``notes``.
    """
    if len(paths) == 1:
        return paths[0]
    def rank(p: Path):
        if kind == "FilteredData":
            parsed = parse_filtered_name(p.name)
            suffix, date_ok = (parsed[2] if parsed else p.name), False
        else:
            m = (_TASK_RE if kind == "TaskData" else _LABELED_RE).match(p.name)
            suffix = m.group(m.lastindex) if m else p.name
            date_ok = prefer_date is not None and kind == "TaskData" and m and m.group(3) == prefer_date
        return (suffix == "", bool(date_ok), p.name)
    chosen = max(paths, key=rank)
    notes.append(f"{kind}: {len(paths)} files for one session ({', '.join(p.name for p in sorted(paths))}); using {chosen.name}")
    return chosen


_PATTERNS = {
    "FilteredData": "PID_COND_processed.csv or PID_processed_COND.csv",
    "LabeledData": "PID_COND_LabeledData.csv",
    "TaskData": "PID_COND_MMDDYY.pickle",
}


def index_files(root: Path, unmatched: list[tuple[str, str]] | None = None) -> dict[str, dict[str, list[Path]]]:
    """Session key -> kind -> files; every other file in the three directories goes to ``unmatched``."""
    found: dict[str, dict[str, list[Path]]] = {}
    dirs = {
        "FilteredData": (root / "fNIRS" / "FilteredData", None),
        "LabeledData": (root / "fNIRS" / "LabeledData", _LABELED_RE),
        "TaskData": (root / "TaskData", _TASK_RE),
    }
    if not dirs["LabeledData"][0].is_dir() and (root / "fNIRS" / "LabelledData").is_dir():
        dirs["LabeledData"] = (root / "fNIRS" / "LabelledData", _LABELED_RE)
    for kind, (d, rx) in dirs.items():
        if not d.is_dir():
            continue
        for p in sorted(d.iterdir()):
            if rx is None:
                parsed = parse_filtered_name(p.name)
                key = f"{parsed[0]}_{parsed[1]}" if parsed else None
            else:
                m = rx.match(p.name)
                key = f"{m.group(1)}_{m.group(2)}" if m else None
            if key is not None:
                found.setdefault(key, {}).setdefault(kind, []).append(p)
            elif unmatched is not None and not p.name.startswith(".") and p.is_file():
                unmatched.append((str(p.relative_to(root)), f"file name matches no {kind} pattern ({_PATTERNS[kind]})"))
    return found


def _parse_times(series: pd.Series, path: Path, column: str, index: pd.Index) -> np.ndarray:
    t = pd.to_datetime(series, errors="coerce", format="mixed")
    bad = t.isna().to_numpy()
    if bad.any():
        i = int(np.argmax(bad))
        raise DataFormatError(path, f"not a timestamp: {series.iloc[i]!r}", row=_row(index, i), column=column)
    return t.astype("int64").to_numpy() / 1e9


def _row(index: pd.Index, i: int) -> int:
    v = index[i]
    return int(v) if isinstance(v, (int, np.integer)) else i


def read_filtered(path: str | Path, expect_pid: str | None = None) -> tuple[np.ndarray, np.ndarray, pd.DataFrame]:
    """Read and validate a FilteredData CSV -> (times s, values (M, 8), frame).

    Rejects: a missing channel or time column, non-numeric or NaN channel
    values, unparsable or non-increasing timestamps, a pid that disagrees
    with the file name. Errors name the file, the row (the file's own index
    column) and the column.
    """
    path = Path(path)
    try:
        df = pd.read_csv(path, index_col=0, dtype={"pid": str, "MARKER": str})
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as exc:
        raise DataFormatError(path, f"not a readable CSV: {exc}") from exc
    for col in ("time", *CHANNELS):
        if col not in df.columns:
            raise DataFormatError(path, f"required column missing (have: {', '.join(map(str, df.columns))})", column=col)
    if len(df) < 2:
        raise DataFormatError(path, f"only {len(df)} data row(s)")
    times = _parse_times(df["time"], path, "time", df.index)
    d = np.diff(times)
    if np.any(d <= 0):
        i = int(np.argmax(d <= 0)) + 1
        raise DataFormatError(path, f"timestamps must increase strictly: {df['time'].iloc[i]} follows "
                                    f"{df['time'].iloc[i - 1]}", row=_row(df.index, i), column="time")
    vals = df[list(CHANNELS)].apply(pd.to_numeric, errors="coerce").to_numpy(dtype=np.float64)
    if not np.all(np.isfinite(vals)):
        i, c = np.argwhere(~np.isfinite(vals))[0]
        raise DataFormatError(path, f"value is NaN or not a number ({df[CHANNELS[c]].iloc[i]!r})",
                              row=_row(df.index, i), column=CHANNELS[c])
    if expect_pid is not None and "pid" in df.columns:
        pids = df["pid"].astype(str).str.strip()
        wrong = (pids.str.zfill(3) != expect_pid).to_numpy()
        if wrong.any():
            i = int(np.argmax(wrong))
            raise DataFormatError(path, f"pid {pids.iloc[i]!r} does not match the file name's {expect_pid}",
                                  row=_row(df.index, i), column="pid")
    return times, vals, df


def read_labeled(path: str | Path, expect_pid: str | None = None) -> pd.DataFrame:
    """Read a LabeledData CSV: fNIRS time, task time, episode and the three labels.

    The array columns (states, actions, ...) are kept as strings; use
    ``parse_array`` on the ones you need. ``pid`` is unpadded here in the
    real data; it is compared zero-padded.
    """
    path = Path(path)
    try:
        df = pd.read_csv(path, index_col=0, dtype={"pid": str})
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as exc:
        raise DataFormatError(path, f"not a readable CSV: {exc}") from exc
    need = ["time", "dateTimestamps", "episode", *LABEL_COLUMNS.values()]
    for col in need:
        if col not in df.columns:
            raise DataFormatError(path, "required column missing", column=col)
    df = df.copy()
    df["_t_fnirs"] = _parse_times(df["time"], path, "time", df.index)
    df["_t_task"] = _parse_times(df["dateTimestamps"], path, "dateTimestamps", df.index)
    for col in ("episode", *LABEL_COLUMNS.values()):
        v = pd.to_numeric(df[col], errors="coerce")
        if v.isna().any():
            i = int(np.argmax(v.isna().to_numpy()))
            raise DataFormatError(path, f"not a number: {df[col].iloc[i]!r}", row=_row(df.index, i), column=col)
        df[col] = v
    for col, allowed in (("binary_optimal", {0, 1}), ("discrete_optimal", {0, 1, 2})):
        bad = ~df[col].isin(allowed).to_numpy()
        if bad.any():
            i = int(np.argmax(bad))
            raise DataFormatError(path, f"label must be one of {sorted(allowed)}, got {df[col].iloc[i]!r}",
                                  row=_row(df.index, i), column=col)
    if expect_pid is not None and "pid" in df.columns:
        wrong = (df["pid"].astype(str).str.strip().str.zfill(3) != expect_pid).to_numpy()
        if wrong.any():
            i = int(np.argmax(wrong))
            raise DataFormatError(path, f"pid {df['pid'].iloc[i]!r} does not match the file name's {expect_pid}",
                                  row=_row(df.index, i), column="pid")
    return df


def parse_array(text: str, where: str = "") -> np.ndarray:
    """Parse a numpy repr string such as '[ 1.2e-03 -4.5\\n  6. ]' into a float array."""
    s = str(text).strip()
    if not (s.startswith("[") and s.endswith("]")):
        raise ValueError(f"{where}not a numpy array string: {s[:40]!r}")
    try:
        return np.array(s[1:-1].replace(",", " ").split(), dtype=np.float64)
    except ValueError as exc:
        raise ValueError(f"{where}not a numpy array string: {s[:40]!r}") from exc


def estimate_clock_offset(labeled: pd.DataFrame | None, fnirs_times: np.ndarray | None = None,
                          fnirs_markers: pd.Series | None = None, task_first_time: float | None = None
                          ) -> tuple[float | None, str]:
    """fNIRS clock minus task clock, in seconds, and how it was obtained.

    Preferred: the median of (fNIRS time - task time) over LabeledData rows,
    each of which pairs an fNIRS sample with the task step nearest in time
    (the median ignores the up-to-one-step jitter of that pairing; about
    +100.7 s for 002_RW; it differs per session: +87.6 s, -2.4 s, -0.06 s
    were measured on other real sessions). Fallback without LabeledData:
    the first fNIRS sample marked TASK_BEGIN minus the first task timestamp
    (within about one burst gap, ~1 s). When no sample is marked TASK_BEGIN
    (some real files hold ``0`` in MARKER) the first fNIRS sample is used
    and the method says so. None if neither is available.
    """
    if labeled is not None and len(labeled):
        d = labeled["_t_fnirs"].to_numpy() - labeled["_t_task"].to_numpy()
        return float(np.median(d)), f"median of LabeledData time - dateTimestamps over {len(d)} rows"
    if fnirs_times is not None and task_first_time is not None:
        if fnirs_markers is None:
            return (float(fnirs_times[0] - task_first_time),
                    "first fNIRS sample - first task timestamp (no MARKER column)")
        hits = np.flatnonzero(fnirs_markers.astype(str).str.contains("TASK_BEGIN", na=False).to_numpy())
        if len(hits):
            return (float(fnirs_times[int(hits[0])] - task_first_time),
                    "first TASK_BEGIN fNIRS sample - first task timestamp")
        seen = sorted({str(v) for v in fnirs_markers.head(10000).tolist()})
        shown = ", ".join(repr(v) for v in seen[:5]) + (", ..." if len(seen) > 5 else "")
        return (float(fnirs_times[0] - task_first_time),
                f"first fNIRS sample - first task timestamp (no sample marked TASK_BEGIN; MARKER holds {shown})")
    return None, "unavailable"


def load_session(filtered: Path, labeled: Path | None = None, task: Path | None = None,
                 notes: list[str] | None = None) -> Session:
    """Load and validate one session; raise DataFormatError on the first problem."""
    parsed = parse_filtered_name(Path(filtered).name)
    if not parsed:
        raise DataFormatError(filtered, f"file name is not {_PATTERNS['FilteredData']}")
    pid, cond, _ = parsed
    times, values, fdf = read_filtered(filtered, expect_pid=pid)
    labels = {g: np.full(len(times), np.nan) for g in LABEL_COLUMNS}
    episode = np.full(len(times), -1, np.int64)
    ldf = None
    session_notes = list(notes or [])
    if labeled is not None:
        ldf = read_labeled(labeled, expect_pid=pid)
        # Join LabeledData rows to FilteredData rows by their fNIRS timestamp (ns exact).
        key_f = np.round(times * 1e6).astype(np.int64)
        key_l = np.round(ldf["_t_fnirs"].to_numpy() * 1e6).astype(np.int64)
        pos = np.searchsorted(key_f, key_l)
        ok = (pos < len(key_f)) & (key_f[np.minimum(pos, len(key_f) - 1)] == key_l)
        if (~ok).any():
            session_notes.append(f"{Path(labeled).name}: {int((~ok).sum())} labelled row(s) have no matching "
                                 "FilteredData timestamp; ignored")
        for g, col in LABEL_COLUMNS.items():
            labels[g][pos[ok]] = ldf[col].to_numpy(dtype=np.float64)[ok]
        episode[pos[ok]] = ldf["episode"].to_numpy(dtype=np.int64)[ok]
    task_first = None
    synthetic = False
    if task is not None:
        td = read_taskdata(task)
        task_first = td.first_time
        synthetic = td.synthetic
    offset, method = estimate_clock_offset(ldf, times, fdf.get("MARKER"), task_first)
    if ldf is None and task_first is not None and not method.startswith("first TASK_BEGIN"):
        session_notes.append(f"clock offset from the first fNIRS sample, not a TASK_BEGIN marker: {method}")
    duration = float(times[-1] - times[0])
    if duration < DEFAULT_SPEC.window_seconds:
        session_notes.append(f"{Path(filtered).name}: {len(times)} samples over {duration:.2f} s, shorter than one "
                             f"{DEFAULT_SPEC.window_seconds:.2f}-s window: it yields no windows")
    if "synthetic" in fdf.columns:
        synthetic = True
    return Session(pid, cond, Path(filtered), Path(labeled) if labeled else None, Path(task) if task else None,
                   times, values, labels, episode, offset, method, synthetic, session_notes)


def load_dataset(dataset_dir: str | Path, task: InteractionTask | str = InteractionTask.POOLED,
                 participants: list[str] | None = None, require_labels: bool = False) -> Dataset:
    """Load every valid robot-domain session; report the rest in ``skipped``.

    task: passive (RW), active (RP) or pooled (both). participants: 3-digit
    ids (ints or unpadded strings are padded). A session whose files fail
    validation is skipped with the error message; a session without
    LabeledData is skipped only when ``require_labels``.
    """
    root = resolve_root(dataset_dir)
    task = InteractionTask(task)
    conds = [c for c, t in SESSION_CONDITIONS.items() if task is InteractionTask.POOLED or t is task]
    want = None if participants is None else {str(p).zfill(3) for p in participants}
    sessions, skipped, notes = [], [], []
    index = index_files(root, unmatched=skipped)
    for key in sorted(index):
        pid, cond = key.split("_")
        if want is not None and pid not in want:
            continue
        if cond not in SESSION_CONDITIONS:
            names = ", ".join(p.name for ps in index[key].values() for p in ps)
            skipped.append((key, f"condition {cond} is not a robot-domain condition "
                                 f"({', '.join(SESSION_CONDITIONS)}); files: {names}"))
            continue
        if cond not in conds:
            continue
        files = index[key]
        if "FilteredData" not in files:
            skipped.append((key, "no FilteredData file"))
            continue
        snotes: list[str] = []
        f = pick_file(files["FilteredData"], "FilteredData", snotes)
        lab = pick_file(files["LabeledData"], "LabeledData", snotes) if "LabeledData" in files else None
        tsk = None
        if "TaskData" in files:
            date = None
            try:
                first = pd.read_csv(f, index_col=0, nrows=1)["time"].iloc[0]
                date = pd.Timestamp(first).strftime("%m%d%y")
            except Exception:  # noqa: BLE001 - the full read below reports the real error
                pass
            tsk = pick_file(files["TaskData"], "TaskData", snotes, prefer_date=date)
        if lab is None and require_labels:
            skipped.append((key, "no LabeledData file"))
            continue
        try:
            s = load_session(f, lab, tsk, snotes)
        except DataFormatError as exc:
            skipped.append((key, str(exc)))
            continue
        sessions.append(s)
        notes += [f"{key}: {n}" for n in s.notes]
        if len(s.times) and s.times[-1] - s.times[0] < DEFAULT_SPEC.window_seconds:
            warnings.warn(f"{key}: session {s.filtered_path.name} is shorter than one "
                          f"{DEFAULT_SPEC.window_seconds:.2f}-s window and yields no windows", stacklevel=2)
    if want is not None:
        missing = sorted(want - {s.participant for s in sessions} - {k.split("_")[0] for k, _ in skipped})
        skipped += [(p, f"no {'/'.join(conds)} files") for p in missing]
    synthetic = (root / SYNTHETIC_MARKER).exists() or any(s.synthetic for s in sessions)
    return Dataset(root, sessions, skipped, notes, synthetic)
