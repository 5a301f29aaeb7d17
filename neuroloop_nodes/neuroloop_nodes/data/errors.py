"""The data layer's errors: each names the file (and row, column) or the array that is wrong."""

from __future__ import annotations

from pathlib import Path

from neuroloop_nodes.configbase import ConfigError

__all__ = ["DataFormatError", "FeatureError", "PairsFileError", "RecordingError"]


class DataFormatError(ValueError):
    """A dataset file violates the expected format; the message names file, row, column."""

    def __init__(self, file: str | Path, message: str, row: int | None = None, column: str | None = None):
        self.file, self.row, self.column = str(file), row, column
        where = str(file)
        if row is not None:
            where += f": row {row}"
        if column is not None:
            where += f", column '{column}'" if row is not None else f": column '{column}'"
        super().__init__(f"{where}: {message}")


class FeatureError(ValueError):
    """A window or sample array does not fit the feature spec."""


class PairsFileError(ValueError):
    """A demonstrations file is not one of ours, or is damaged."""


class RecordingError(ConfigError):
    """A recording file (XDF, SNIRF) or its channel map cannot be read as the decoder's input."""
