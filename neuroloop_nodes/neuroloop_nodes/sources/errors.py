"""The window sources' errors, in one place (the sources that raise them re-export their own)."""

from __future__ import annotations

from neuroloop_nodes.configbase import ConfigError

__all__ = ["RecordingError", "LslError", "StreamNotFound"]


class RecordingError(ConfigError):
    """A recording file cannot be replayed as the decoder's input."""


class LslError(RuntimeError):
    """An LSL stream is missing or is not what the decoder expects."""


class StreamNotFound(LslError):
    """No stream of that name and type is visible (yet)."""
