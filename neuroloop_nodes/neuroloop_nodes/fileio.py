"""Writes that never leave a half-written file behind.

``atomic_write`` writes to a temporary file beside the target, flushes and fsyncs it, renames it
over the target and fsyncs the directory. A reader, a crash, kill -9 or a full disk therefore
sees the old file or the new one, never part of one; on failure the temporary file is removed
and ``WriteError`` (an OSError, with the errno kept) names the file and says it is unchanged.
"""

from __future__ import annotations

import errno
import json
import os
from pathlib import Path
from typing import BinaryIO, Callable

__all__ = ["WriteError", "atomic_write", "atomic_write_text", "fsync_dir", "allow_in_checkpoints",
           "CHECKPOINT_TYPES"]

# Plain data types a module keeps in checkpoints (agent.learner.checkpoint_safe_globals adds numpy's
# and the core's): the one list torch's weights_only unpickler may build beyond tensors and builtins.
CHECKPOINT_TYPES: list[type] = []


def allow_in_checkpoints(*types: type) -> None:
    """Let checkpoints hold these plain dataclasses (called by the module that defines them)."""
    for t in types:
        if t not in CHECKPOINT_TYPES:
            CHECKPOINT_TYPES.append(t)


class WriteError(OSError):
    """A file could not be written; the previous version (if any) is intact."""


def fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # e.g. a platform without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write(path: str | Path, write: Callable[[BinaryIO], None]) -> Path:
    """Call ``write(fh)`` on a temporary file, then put it in place of ``path`` atomically."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        try:
            tmp.unlink()
        except FileNotFoundError:
            pass
        what = "the disk is full" if exc.errno in (errno.ENOSPC, errno.EDQUOT) else (exc.strerror or str(exc))
        raise WriteError(exc.errno, f"writing {path}: {what}; "
                         f"{'the previous ' + path.name + ' is unchanged' if path.exists() else 'nothing was written'}"
                         ) from exc
    fsync_dir(path.parent)
    for stale in path.parent.glob(f".{path.name}.*.tmp"):  # left by a writer killed mid-write (kill -9)
        try:
            stale.unlink()
        except OSError:
            pass
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write(path, lambda fh: fh.write(text.encode()))


def read_json_object(path: str | Path) -> dict | None:
    """A run's small JSON record (applied.json, injection.json) as a dict; None where it is absent,
    unreadable or not an object (the readers say so in their own words)."""
    try:
        d = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    return d if isinstance(d, dict) else None
