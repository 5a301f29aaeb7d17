"""The window sources' errors, in one place (the sources that raise them re-export their own)."""

from __future__ import annotations

from neuroloop_nodes.data.errors import RecordingError  # re-exported: the readers live in data/recordings.py

__all__ = ["RecordingError", "LslError", "StreamNotFound"]


class LslError(RuntimeError):
    """An LSL stream is missing or is not what the decoder expects."""


class StreamNotFound(LslError):
    """No stream of that name and type is visible (yet)."""
