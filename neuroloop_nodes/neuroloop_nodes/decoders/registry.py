"""Pluggable decoders: a name -> factory registry and the decode result type.

Why a registry: the decoder ROS node and the cross-fitting helper create
decoders by name, so a real-time decoder (e.g. over Lab Streaming Layer) can
be added with ``register("lsl", LslDecoder)`` without touching them. Any
registered class must offer the ``Decoder`` protocol below; artifacts store
their registry name, so ``load_artifact`` finds the class again.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np

from neuroloop_nodes.types import Granularity


@dataclass
class DecodeResult:
    """One decoded window. predicted_class is -1 for the continuous granularity."""

    predicted_class: int
    confidence: float
    probabilities: np.ndarray  # (n_classes,), empty for continuous
    error_estimate: float  # regressor output in [0, 1]; NaN for classifiers


@runtime_checkable
class Decoder(Protocol):
    name: str
    granularity: Granularity

    def decode(self, x: np.ndarray) -> DecodeResult:
        """Decode one window (samples x channels) or one feature vector."""

    def decode_batch(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(classes (N,), confidence (N,), probabilities (N, K), error_estimate (N,))."""


_REGISTRY: dict[str, Callable[..., Any]] = {}


def register(name: str, factory: Callable[..., Any] | None = None):
    """Register a decoder factory under ``name`` (usable as a decorator)."""

    def _do(f):
        if name in _REGISTRY and _REGISTRY[name] is not f:
            raise ValueError(f"decoder name '{name}' is already registered to {_REGISTRY[name]!r}")
        _REGISTRY[name] = f
        return f

    return _do(factory) if factory is not None else _do


def _ensure_builtin() -> None:
    from neuroloop_nodes.decoders import lda, mlp  # noqa: F401  (register "lda", "mlp")


def available() -> list[str]:
    _ensure_builtin()
    return sorted(_REGISTRY)


def create(name: str, **kwargs):
    """Instantiate the decoder registered as ``name``."""
    _ensure_builtin()
    if name not in _REGISTRY:
        raise KeyError(f"unknown decoder '{name}'; registered: {', '.join(sorted(_REGISTRY))}")
    return _REGISTRY[name](**kwargs)


def load_artifact(path: str | Path, feature_spec=None):
    """Load a saved decoder of any registered kind (the JSON metadata names it)."""
    _ensure_builtin()
    meta_path = Path(path).with_suffix(".json")
    try:
        meta = json.loads(meta_path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"decoder artifact metadata not found: {meta_path}") from None
    name = meta.get("decoder")
    if name not in _REGISTRY:
        raise KeyError(f"{meta_path}: field 'decoder' is {name!r}; registered: {', '.join(sorted(_REGISTRY))}")
    return _REGISTRY[name].load(path, feature_spec=feature_spec)
