"""Converting a trusted ``.joblib`` decoder artifact of an earlier version to ``.skops``
(`./nl decoders convert BASE --trust-pickle`)."""

from __future__ import annotations

from pathlib import Path

from neuroloop_nodes.decoders.artifact import LEGACY_SUFFIX, ArtifactError, dump_models, model_path
from neuroloop_nodes.decoders.per_participant import PerParticipantDecoder

__all__ = ["convert_legacy"]


def convert_legacy(base: str | Path) -> Path:
    """``<base>.joblib`` -> ``<base>.skops``, for a file the user trusts (it is unpickled once, here).

    The bundle of per-participant decoders stored whole decoder objects; they become the plain
    parts the new format keeps (``PerParticipantDecoder.model_parts``)."""
    # joblib only to read a legacy artifact
    import joblib

    base = Path(base).with_suffix("")
    legacy = base.with_suffix(LEGACY_SUFFIX)
    if not legacy.is_file():
        raise ArtifactError(f"no legacy model file {legacy}")
    blob = joblib.load(legacy)
    if isinstance(blob, dict) and "members" in blob:
        parts = PerParticipantDecoder.parts_of(blob["members"], blob["everyone"])
    else:
        parts = {"model": blob["model"], "regression_confidence": float(blob["regression_confidence"])}
    return dump_models(parts, model_path(base))
