"""Decoder model files that load without running code: skops, with an explicit list of trusted types.

A joblib or pickle file runs whatever code it names as it loads, so a decoder someone shared
could run anything. An artifact is ``<base>.json`` (what the model is: decoder, granularity,
config, feature spec; plain JSON) plus ``<base>.skops``: the fitted scikit-learn estimators,
floats and dicts, written with skops, whose loader builds only the types it is told to trust.
We trust skops' own defaults (scikit-learn estimators, numpy and scipy containers) and the
private scikit-learn types in ``TRUSTED_TYPES``; a file that holds anything else is refused, naming the file and the
types. Artifacts of earlier versions (``<base>.joblib``) are refused with the command that
converts one you trust (``./nl decoders convert BASE --trust-pickle``).
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["MODEL_SUFFIX", "LEGACY_SUFFIX", "TRUSTED_TYPES", "ArtifactError", "model_path", "dump_models",
           "load_models"]

MODEL_SUFFIX = ".skops"
LEGACY_SUFFIX = ".joblib"
# Beyond skops' defaults, private scikit-learn types our decoders hold: the MLP's optimiser state (a
# loaded MLP can be trained on) and the calibrated classifiers' per-fold calibrators.
TRUSTED_TYPES = (
    "sklearn.neural_network._stochastic_optimizers.AdamOptimizer",
    "sklearn.calibration._CalibratedClassifier",
    "sklearn.calibration._SigmoidCalibration",
    "sklearn.calibration._TemperatureScaling",
)


class ArtifactError(ValueError):
    """A decoder artifact is missing, malformed, or does not fit this build."""


def model_path(path: str | Path) -> Path:
    """``<base>.skops`` of an artifact given as its base, its .json or its model file."""
    return Path(path).with_suffix("").with_suffix(MODEL_SUFFIX)


def dump_models(obj, path: str | Path) -> Path:
    """Write ``obj`` (estimators, arrays, floats, dicts) to ``path`` atomically."""
    # skops only when an artifact is written or read
    import skops.io as sio

    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    sio.dump(obj, tmp)
    os.replace(tmp, path)
    return path


def load_models(path: str | Path):
    """Load a model file written by ``dump_models``; ArtifactError names the file and any type it
    holds that this build does not trust (nothing of the file runs to find out)."""
    # skops only when an artifact is written or read
    import skops.io as sio

    path = Path(path)
    if not path.is_file():
        legacy = path.with_suffix(LEGACY_SUFFIX)
        if legacy.is_file():
            raise ArtifactError(
                f"{legacy}: a joblib (pickle) decoder model, which would run any code it names as it loads; "
                f"not loaded. Retrain the decoder, or, if you trust the file, convert it once: "
                f"./nl decoders convert {path.with_suffix('')} --trust-pickle")
        raise ArtifactError(f"decoder artifact file missing: {path}")
    try:
        untrusted = sorted(set(sio.get_untrusted_types(file=path)) - set(TRUSTED_TYPES))
    except Exception as exc:  # noqa: BLE001 - not a skops file, truncated, corrupt
        raise ArtifactError(f"{path}: cannot load the decoder model ({type(exc).__name__}: {exc}); the file "
                            f"({path.stat().st_size} bytes) is not a readable skops file, truncated or corrupt: "
                            "copy the artifact again or retrain") from exc
    if untrusted:
        raise ArtifactError(f"{path}: holds types this build does not trust: {untrusted}; not loaded "
                            f"(trusted: scikit-learn, numpy and scipy types, and {list(TRUSTED_TYPES)})")
    return sio.load(path, trusted=list(TRUSTED_TYPES))
