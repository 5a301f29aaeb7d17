"""The results store of one sweep, on disk.

Layout under ``<out>/<sweep name>/``::

    sweep.yaml            the sweep as run (resolved: seeds, defaults)
    trials.csv            the manifest: one row per trial (factors, seed, studies)
    provenance.json       git revision (+ dirty flag), package versions, python, host, start time
    dataset/              the generated synthetic dataset (dataset.synthetic only)
    demos/                decoded demonstrations, one .npz per task x granularity (decoded once; no pickle)
    trials/<name>/        config.yaml, results.csv (the Trainer's), results.parquet, status.json,
                          checkpoint.pt (while running; removed when done unless kept)
    results.parquet       every trial's rows, concatenated (``collect``)
    runner.log            what each runner invocation did (skipped, ran, retried, failed)

``results.parquet`` of a trial is rewritten after every evaluation (one row
per evaluation checkpoint), with the provenance and the trial's resolved
config in the Parquet schema metadata. ``status.json`` says ``running``,
``done`` or ``failed`` (with attempts, error, traceback, wall time); a trial
is finished only when its status is ``done`` and its parquet is readable.
"""

from __future__ import annotations

import json
import os
import platform
import socket
import subprocess
import time
from importlib import metadata
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

__all__ = ["ResultsStore", "provenance", "write_parquet", "read_parquet_meta", "atomic_write_text"]

PACKAGES = ("neuroloop_nodes", "torch", "numpy", "mujoco", "gymnasium", "gymnasium-robotics", "scikit-learn",
            "scipy", "pandas", "pyarrow", "matplotlib", "ray")
_PROV_CACHE: dict | None = None


def _git(*args: str) -> str:
    here = Path(__file__).resolve().parent
    try:
        return subprocess.run(["git", *args], cwd=here, capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


def provenance(refresh: bool = False) -> dict[str, Any]:
    """Git revision, dirty flag, package versions, python, host (cached per process)."""
    global _PROV_CACHE
    if _PROV_CACHE is not None and not refresh:
        return dict(_PROV_CACHE)
    versions = {}
    for p in PACKAGES:
        try:
            versions[p] = metadata.version(p)
        except metadata.PackageNotFoundError:
            versions[p] = None
    rev = _git("rev-parse", "HEAD")
    dirty = bool(_git("status", "--porcelain", "--untracked-files=no")) if rev else None
    _PROV_CACHE = {"git_revision": rev or None, "git_dirty": dirty, "packages": versions,
                   "python": platform.python_version(), "host": socket.gethostname(), "platform": platform.platform(),
                   "cpu_count": os.cpu_count()}
    return dict(_PROV_CACHE)


def atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_parquet(df: pd.DataFrame, path: Path, meta: dict[str, Any]) -> Path:
    """Atomic Parquet write with ``meta`` (JSON) in the schema metadata under b'neuroloop'."""

    table = pa.Table.from_pandas(df, preserve_index=False)
    md = dict(table.schema.metadata or {})
    md[b"neuroloop"] = json.dumps(meta, default=str).encode()
    table = table.replace_schema_metadata(md)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)
    return path


def read_parquet_meta(path: Path) -> dict[str, Any]:

    md = pq.read_schema(path).metadata or {}
    return json.loads(md.get(b"neuroloop", b"{}"))


class ResultsStore:
    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)

    # -- paths -----------------------------------------------------------------------------
    def trial_dir(self, name: str) -> Path:
        return self.root / "trials" / name

    def status_path(self, name: str) -> Path:
        return self.trial_dir(name) / "status.json"

    def results_path(self, name: str) -> Path:
        return self.trial_dir(name) / "results.parquet"

    @property
    def dataset_dir(self) -> Path:
        return self.root / "dataset"

    @property
    def demos_dir(self) -> Path:
        return self.root / "demos"

    # -- status ----------------------------------------------------------------------------
    def status(self, name: str) -> dict:
        try:
            return json.loads(self.status_path(name).read_text())
        except (FileNotFoundError, json.JSONDecodeError):
            return {}

    def write_status(self, name: str, **fields) -> dict:
        d = self.trial_dir(name)
        d.mkdir(parents=True, exist_ok=True)
        st = {**self.status(name), **fields, "updated": time.strftime("%Y-%m-%dT%H:%M:%S")}
        atomic_write_text(self.status_path(name), json.dumps(st, indent=2, default=str))
        return st

    def is_done(self, name: str) -> bool:
        if self.status(name).get("status") != "done":
            return False
        try:
            pd.read_parquet(self.results_path(name))
        except Exception:  # noqa: BLE001 - missing or unreadable: not done
            return False
        return True

    def log(self, line: str) -> None:
        self.root.mkdir(parents=True, exist_ok=True)
        with open(self.root / "runner.log", "a") as fh:
            fh.write(f"{time.strftime('%Y-%m-%dT%H:%M:%S')} {line}\n")

    # -- results ---------------------------------------------------------------------------
    def write_trial_results(self, name: str, df: pd.DataFrame, meta: dict) -> Path:
        self.trial_dir(name).mkdir(parents=True, exist_ok=True)
        return write_parquet(df, self.results_path(name), meta)

    def manifest(self) -> pd.DataFrame:
        return pd.read_csv(self.root / "trials.csv", keep_default_na=False, na_values=[""])

    def collect(self, write: bool = True) -> pd.DataFrame:
        """All finished trials' rows joined with the manifest's factors (one row per evaluation)."""
        man = self.manifest()
        frames = []
        for name in man["trial"]:
            if self.is_done(name):
                df = pd.read_parquet(self.results_path(name))
                df["trial"] = name
                frames.append(df)
        if not frames:
            return pd.DataFrame()
        res = pd.concat(frames, ignore_index=True)
        keep = [c for c in res.columns if c not in man.columns or c == "trial"]
        out = res[keep].merge(man, on="trial", how="left", validate="many_to_one")
        if write:
            meta = {"provenance": json.loads((self.root / "provenance.json").read_text())
                    if (self.root / "provenance.json").is_file() else provenance()}
            write_parquet(out, self.root / "results.parquet", meta)
        return out
