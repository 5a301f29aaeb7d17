"""Pluggable decoders: a name -> factory registry, and decoder artifacts found again by name.

Why a registry: the decoder ROS node and the cross-fitting helper create
decoders by name, so a real-time decoder (e.g. over Lab Streaming Layer) can
be added with ``register("lsl", LslDecoder)`` without touching them. Any
registered class must offer the ``Decoder`` protocol (decoders/protocol.py); artifacts store
their registry name, so ``load_artifact`` finds the class again.

Third-party decoders plug in without editing NeuroLoop: a package installed
beside it declares an entry point in the ``neuroloop.decoders`` group, e.g.
in its pyproject.toml ``[project.entry-points."neuroloop.decoders"]
mydec = "mypkg.decoder:MyDecoder"``; the entry point's name is the decoder
name (``decoder: mydec``) and its object the factory.

``build`` is how the decoder node makes one from its parameters: a decoder is its name plus
keyword arguments (``decoder_params``); an artifact is one way to give its trained state, and
is required only by decoders that say so (``requires_artifact = True``: the built-in MLP and
LDA, which may instead be trained at start on ``train_dataset``).
"""

from __future__ import annotations

import importlib
import json
import warnings
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any, Callable

import yaml

from neuroloop_nodes.configbase import ConfigError
from neuroloop_nodes.decoders.artifact import ArtifactError
from neuroloop_nodes.decoders.protocol import DecodeResult, Decoder  # noqa: F401 - re-exported: their home before protocol.py


_REGISTRY: dict[str, Callable[..., Any]] = {}


def register(name: str, factory: Callable[..., Any] | None = None):
    """Register a decoder factory under ``name`` (usable as a decorator)."""

    def _do(f):
        if name in _REGISTRY and _REGISTRY[name] is not f:
            raise ValueError(f"decoder name '{name}' is already registered to {_REGISTRY[name]!r}")
        _REGISTRY[name] = f
        return f

    return _do(factory) if factory is not None else _do


ENTRY_POINT_GROUP = "neuroloop.decoders"
BUILTIN_MODULES = ("lda", "mlp", "per_participant", "sequence", "routed")  # each registers its own name
_plugins_loaded = False


def _ensure_builtin() -> None:
    global _plugins_loaded

    # The built-ins register themselves on import, as a plugin does on load. They are imported by
    # name so that this registry stays below the decoders it lists (they import register from it).
    for module in BUILTIN_MODULES:
        importlib.import_module(f"neuroloop_nodes.decoders.{module}")

    if _plugins_loaded:
        return
    _plugins_loaded = True

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in _REGISTRY:
            continue  # a built-in or an explicit register() wins
        try:
            _REGISTRY[ep.name] = ep.load()
        except Exception as exc:  # a broken plugin must not take the built-in decoders down

            warnings.warn(f"decoder plugin {ep.name!r} ({ep.value}, entry point group {ENTRY_POINT_GROUP!r}) "
                          f"failed to load: {exc!r}", stacklevel=2)


def available() -> list[str]:
    _ensure_builtin()
    return sorted(_REGISTRY)


def factory_of(name: str):
    """The factory registered as ``name`` (built-ins and plugins loaded first), or None."""
    _ensure_builtin()
    return _REGISTRY.get(name)


def create(name: str, **kwargs):
    """Instantiate the decoder registered as ``name``."""
    _ensure_builtin()
    if name not in _REGISTRY:
        raise KeyError(f"unknown decoder '{name}'; registered: {', '.join(sorted(_REGISTRY))}")
    return _REGISTRY[name](**kwargs)


def artifact_paths(path: str | Path) -> tuple[Path, Path]:
    """(<base>.json, <base>.skops) of an artifact given as its base, its .json or its .skops."""
    base = Path(path).with_suffix("")  # the convention MLPDecoder.save/load use
    return base.with_suffix(".json"), base.with_suffix(".skops")


def read_artifact_meta(path: str | Path) -> tuple[Path, dict]:
    """An artifact's JSON metadata, checked; every error names the file and the field.

    Refuses a file that is not valid JSON (a truncated copy), that is not an
    object, or whose ``feature_spec`` no longer hashes to its
    ``feature_spec_id`` (the spec was edited but the id was not: the id the
    loader checks would not describe the features the model was trained on).
    """

    meta_path, _ = artifact_paths(path)
    try:
        text = meta_path.read_text()
    except FileNotFoundError:
        raise FileNotFoundError(f"decoder artifact metadata not found: {meta_path}") from None
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ArtifactError(f"{meta_path}: not valid JSON ({exc}; {len(text)} bytes: truncated or corrupt?); "
                            "copy the artifact again or retrain") from None
    if not isinstance(meta, dict):
        raise ArtifactError(f"{meta_path}: expected a JSON object, got {type(meta).__name__}")
    if "feature_spec" in meta or "feature_spec_id" in meta:
        # lazy: data.features loads pandas; importing this module does not
        from neuroloop_nodes.data.features import FeatureSpec

        try:
            spec = FeatureSpec.from_dict(meta["feature_spec"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ArtifactError(f"{meta_path}: field 'feature_spec' is missing or malformed ({exc!r})") from None
        if spec.spec_id != meta.get("feature_spec_id"):
            raise ArtifactError(
                f"{meta_path}: field 'feature_spec' hashes to {spec.spec_id!r} but field 'feature_spec_id' is "
                f"{meta.get('feature_spec_id')!r}: the metadata was edited after training; refusing it "
                "(retrain the decoder, or restore the original .json)")
    return meta_path, meta


def load_artifact(path: str | Path, feature_spec=None):
    """Load a saved decoder of any registered kind (the JSON metadata names it).

    Errors name the file: a missing or truncated ``.json`` / ``.skops`` (decoders/artifact.py), an
    unknown decoder name, a feature spec whose id does not match its content
    or this build's spec.
    """
    _ensure_builtin()

    meta_path, model_path = artifact_paths(path)
    _, meta = read_artifact_meta(path)
    name = meta.get("decoder")
    if name not in _REGISTRY:
        raise KeyError(f"{meta_path}: field 'decoder' is {name!r}; registered: {', '.join(sorted(_REGISTRY))}")
    try:
        return _REGISTRY[name].load(path, feature_spec=feature_spec)
    except (ArtifactError, FileNotFoundError, KeyboardInterrupt):
        raise
    except Exception as exc:  # noqa: BLE001 - a truncated or corrupt model file: say which file
        raise ArtifactError(f"{model_path}: cannot load the decoder model ({type(exc).__name__}: {exc}); "
                            f"the file ({model_path.stat().st_size if model_path.exists() else 0} bytes) is "
                            "truncated or corrupt: copy the artifact again or retrain") from exc


def parse_decoder_params(text: str | dict) -> dict:
    """``decoder_params``: a mapping (nested keys of a parameters file), "k=v,k=v" (values read as YAML
    scalars) or a YAML/JSON mapping "{k: v}"."""

    if isinstance(text, dict):
        return dict(text)
    text = str(text).strip()
    if not text:
        return {}
    try:
        if text.startswith("{"):
            params = yaml.safe_load(text)
        else:
            pairs = [p.split("=", 1) for p in text.split(",") if p.strip()]
            if any(len(p) != 2 for p in pairs):
                raise ValueError("expected name=value pairs separated by commas")
            params = {k.strip(): yaml.safe_load(v) for k, v in pairs}
    except (yaml.YAMLError, ValueError) as exc:
        raise ConfigError(f"parameter 'decoder_params' must be 'name=value,...' or a mapping '{{name: value}}', "
                          f"got {text!r} ({exc})") from None
    if not isinstance(params, dict):
        raise ConfigError(f"parameter 'decoder_params' must be a mapping, got {text!r}")
    return params
