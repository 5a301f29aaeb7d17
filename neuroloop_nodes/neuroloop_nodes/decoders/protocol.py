"""What a decoder is: the result of decoding one window, and the protocols a decoder offers.

Every decoder offers ``Decoder``. The other protocols are capabilities a decoder or its
factory may add; the registry, the decoder factory, the decoder node and cross-fitting ask for
them with ``isinstance`` (they are runtime-checkable) and never probe other attributes, so this
module is the whole contract a plugin reads:

- ``Decoder``: ``name``, ``granularity``, ``decode``, ``decode_batch`` (required);
- ``FeatureDecoder``: decodes the features of its own ``feature_spec``, normalised by its
  ``normaliser``; ``input_spec_id`` says what its input means (the built-ins; without it the
  node computes the default features and does not normalise);
- ``RoutingDecoder``: ``decode_windows`` routes each window to a participant's model (the
  per-participant bundle);
- ``SavedDecoder``: ``save`` / classmethod ``load``: an artifact ``load_artifact`` finds again;
- ``TrainedFactory``: ``requires_artifact``: the decoder must be trained, so the node needs an
  artifact or a ``train_dataset``;
- ``ConfiguredFactory``: ``config_class``: the factory takes its settings as one typed config;
- ``DatasetTrainedFactory``: ``train_from_dataset`` fits it from a dataset's sessions.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from neuroloop_nodes.types import DecodeResult, Granularity  # DecodeResult: re-exported, the decoders' return type

if TYPE_CHECKING:  # annotations only: the data layer is below, but the protocol needs no import of it
    from neuroloop_nodes.data.features import FeatureSpec, NormaliserSpec

__all__ = ["DecodeResult", "Decoder", "FeatureDecoder", "RoutingDecoder", "SavedDecoder", "TrainedFactory",
           "ConfiguredFactory", "DatasetTrainedFactory", "PROTOCOLS"]



@runtime_checkable
class Decoder(Protocol):
    name: str
    granularity: Granularity

    def decode(self, x: np.ndarray) -> DecodeResult:
        """Decode one window (samples x channels) or one feature vector."""

    def decode_batch(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(classes (N,), confidence (N,), probabilities (N, K), error_estimate (N,))."""


@runtime_checkable
class FeatureDecoder(Decoder, Protocol):
    feature_spec: FeatureSpec
    normaliser: NormaliserSpec | None

    @property
    def input_spec_id(self) -> str:
        """The feature spec's id, plus the normaliser's where the inputs are normalised."""


@runtime_checkable
class RoutingDecoder(Decoder, Protocol):
    def decode_windows(self, x: np.ndarray, participants, sessions, start_times):
        """As decode_batch, each window by the model of its participant (and session, start time)."""


@runtime_checkable
class StreamDecoder(Decoder, Protocol):
    """Decodes a window with the windows of its episode seen before it (decoders/sequence.py): fed
    in arrival order, with each window's participant and episode."""

    def decode_stream(self, x: np.ndarray, participants, episodes):
        ...


@runtime_checkable
class SavedDecoder(Decoder, Protocol):
    def save(self, path: str | Path, extra: dict | None = None) -> Path:
        """Write <base>.json (metadata, naming the registry name) and <base>.skops."""

    @classmethod
    def load(cls, path: str | Path, feature_spec: Any = None) -> Decoder:
        """The decoder ``save`` wrote."""


@runtime_checkable
class TrainedFactory(Protocol):
    requires_artifact: bool


@runtime_checkable
class ConfiguredFactory(Protocol):
    config_class: type


@runtime_checkable
class DatasetTrainedFactory(Protocol):
    def train_from_dataset(self, dataset: str, task: str, granularity: str, params: dict) -> Decoder:
        """Fit the decoder from a dataset's sessions (what the node's ``train_dataset`` does)."""


# decoder protocols, then factory protocols: what tests/decoders/test_protocol.py holds the code to
PROTOCOLS = (Decoder, FeatureDecoder, RoutingDecoder, SavedDecoder, TrainedFactory, ConfiguredFactory,
             DatasetTrainedFactory)
