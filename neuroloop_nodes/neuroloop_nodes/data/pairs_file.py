"""Decoded demonstrations on disk without pickle: one ``.npz`` of plain arrays plus a JSON header.

A pickle runs whatever code it names as it loads; a demonstration cache someone shared must not.
``save_pairs`` writes a list of (Episode, Feedback | None) as numpy arrays, each field of every
episode concatenated (with the episodes' lengths to cut them apart again) and the scalars in a
JSON header; ``load_pairs`` reads it with ``allow_pickle=False``, so nothing in the file runs, and
gives back equal arrays of the same dtypes. Errors name the file and what is wrong.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import numpy as np

from neuroloop_nodes.data.errors import PairsFileError
from neuroloop_nodes.types import Episode, Feedback, Granularity

__all__ = ["FORMAT", "PairsFileError", "save_pairs", "load_pairs"]

FORMAT = "neuroloop-demonstrations-v1"
_EP_STEPS = ("actions", "rewards", "successes")  # (T, ...)
_EP_OBS = ("obs", "achieved_goal")  # (T + 1, ...)


def _cat(parts: list[np.ndarray], like: np.ndarray | None = None) -> np.ndarray:
    if parts:
        return np.concatenate(parts, axis=0)
    return np.zeros((0,), np.float32) if like is None else like[:0]


def save_pairs(path: str | Path, pairs: list[tuple[Episode, Feedback | None]], key: dict | None = None) -> Path:
    """Write ``pairs`` (and the ``key`` it was made with) to ``path`` atomically."""
    path = Path(path)
    eps = [ep for ep, _ in pairs]
    fbs = [fb for _, fb in pairs]
    T = np.array([ep.n_steps for ep in eps], np.int64)
    arrays: dict[str, np.ndarray] = {"steps": T}
    for f in _EP_OBS + _EP_STEPS:
        arrays[f] = _cat([np.asarray(getattr(ep, f)) for ep in eps])
    arrays["desired_goal"] = np.stack([np.asarray(ep.desired_goal) for ep in eps]) if eps else np.zeros((0, 3), np.float32)
    has_times = np.array([ep.step_times is not None for ep in eps], bool)
    arrays["has_step_times"] = has_times
    arrays["step_times"] = _cat([np.asarray(ep.step_times) for ep in eps if ep.step_times is not None])
    label_keys = sorted({k for ep in eps for k in ep.labels})
    for k in label_keys:
        arrays[f"has_label.{k}"] = np.array([k in ep.labels for ep in eps], bool)
        arrays[f"label.{k}"] = _cat([np.asarray(ep.labels[k]) for ep in eps if k in ep.labels])
    has_fb = np.array([fb is not None for fb in fbs], bool)
    arrays["has_feedback"] = has_fb
    real = [fb for fb in fbs if fb is not None]
    arrays["predicted_class"] = _cat([np.asarray(fb.predicted_class) for fb in real])
    arrays["confidence"] = _cat([np.asarray(fb.confidence) for fb in real])
    has_err = np.array([fb is not None and fb.error_estimate is not None for fb in fbs], bool)
    arrays["has_error_estimate"] = has_err
    arrays["error_estimate"] = _cat([np.asarray(fb.error_estimate) for fb in real if fb.error_estimate is not None])
    header = {"format": FORMAT, "key": key, "n": len(pairs), "label_keys": label_keys,
              "episode_id": [int(ep.episode_id) for ep in eps], "source": [ep.source for ep in eps],
              "participant": [ep.participant for ep in eps],
              "granularity": [None if fb is None else Granularity(fb.granularity).value for fb in fbs]}
    arrays["header.json"] = np.frombuffer(json.dumps(header, default=str).encode(), np.uint8)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
    os.replace(tmp, path)
    return path


def _check_array_sizes(path: Path, z) -> None:
    """Each array's header against the bytes the archive holds for it, before any is read: a header
    claiming a shape the file cannot hold would otherwise ask for that much memory."""
    for info in z.zip.infolist():
        with z.zip.open(info) as fh:
            version = np.lib.format.read_magic(fh)
            read = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}.get(version)
            if read is None:
                raise PairsFileError(f"{path}: array {info.filename} has .npy format version {version}, expected 1.0 or 2.0")
            shape, _, dtype = read(fh)
            claimed = int(np.prod(shape, dtype=object)) * dtype.itemsize
            held = info.file_size - fh.tell()
        if claimed != held:
            raise PairsFileError(f"{path}: damaged demonstrations file: array {info.filename} claims shape "
                                 f"{tuple(shape)} of {dtype} ({claimed:,} bytes) but holds {held:,} bytes")


def load_pairs(path: str | Path) -> tuple[dict | None, list[tuple[Episode, Feedback | None]]]:
    """(key, pairs) of a file ``save_pairs`` wrote; PairsFileError names the file otherwise."""
    path = Path(path)
    try:
        z = np.load(path, allow_pickle=False)
        _check_array_sizes(path, z)
        header = json.loads(bytes(z["header.json"]).decode())
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:  # a pickle, a cut zip, no header
        raise PairsFileError(f"{path}: not a NeuroLoop demonstrations file ({type(exc).__name__}: {exc}); "
                             "caches of earlier versions were pickles, which are not loaded") from None
    if not isinstance(header, dict):
        raise PairsFileError(f"{path}: its header.json holds a {type(header).__name__}, expected an object "
                             f"with field 'format' {FORMAT!r}")
    if header.get("format") != FORMAT:
        raise PairsFileError(f"{path}: field 'format' is {header.get('format')!r}, expected {FORMAT!r}")
    try:
        a = {k: z[k] for k in z.files if k != "header.json"}
        T = a["steps"]
        off = np.concatenate([[0], np.cumsum(T)])
        off1 = np.concatenate([[0], np.cumsum(T + 1)])
        cursors = {"step_times": 0, "error_estimate": 0, **{f"label.{k}": 0 for k in header["label_keys"]}}
        fb_off = 0
        out = []
        for i in range(int(header["n"])):
            t = int(T[i])

            def take(name: str) -> np.ndarray:
                start = cursors[name]
                cursors[name] = start + t
                return a[name][start:start + t].copy()

            labels = {k: take(f"label.{k}") for k in header["label_keys"] if a[f"has_label.{k}"][i]}
            ep = Episode(obs=a["obs"][off1[i]:off1[i + 1]].copy(), achieved_goal=a["achieved_goal"][off1[i]:off1[i + 1]].copy(),
                         desired_goal=a["desired_goal"][i].copy(), actions=a["actions"][off[i]:off[i + 1]].copy(),
                         rewards=a["rewards"][off[i]:off[i + 1]].copy(), successes=a["successes"][off[i]:off[i + 1]].copy(),
                         episode_id=int(header["episode_id"][i]), source=str(header["source"][i]),
                         participant=str(header["participant"][i]),
                         step_times=take("step_times") if a["has_step_times"][i] else None, labels=labels)
            fb = None
            if a["has_feedback"][i]:
                fb = Feedback(Granularity(header["granularity"][i]), a["predicted_class"][fb_off:fb_off + t].copy(),
                              a["confidence"][fb_off:fb_off + t].copy(),
                              take("error_estimate") if a["has_error_estimate"][i] else None)
                fb_off += t
            out.append((ep, fb))
    except (KeyError, IndexError, ValueError, TypeError) as exc:
        raise PairsFileError(f"{path}: damaged demonstrations file ({type(exc).__name__}: {exc})") from None
    return header.get("key"), out
