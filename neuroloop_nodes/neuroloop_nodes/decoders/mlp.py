"""The paper's MLP performance decoders (registered as "mlp").

Binary and ternary: ``MLPClassifier`` with hidden layers (75, 50, 5);
continuous: ``MLPRegressor`` (150, 75, 5); relu, adam, early stopping, on
``StandardScaler``-ed features (the DSphi channels are 10-100x the DSI ones).
Fitting, calibration, decoding and the artifact are every scikit-learn
decoder's (``decoders/sklearn_decoder.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

from sklearn.neural_network import MLPClassifier, MLPRegressor
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from neuroloop_nodes.configbase import ConfigError, ConfigSection
from neuroloop_nodes.decoders.registry import register
from neuroloop_nodes.decoders.sklearn_decoder import (BALANCE_CLASSES, CALIBRATE, CALIBRATION_FRACTION, SklearnDecoder,
                                                      check_fitting)
from neuroloop_nodes.types import Granularity


@dataclass
class MLPConfig(ConfigSection):
    """MLP decoder hyper-parameters; defaults are the paper's."""

    classifier_hidden: tuple = (75, 50, 5)
    regressor_hidden: tuple = (150, 75, 5)
    alpha: float = 1e-4
    learning_rate_init: float = 1e-3
    max_iter: int = 300
    validation_fraction: float = 0.1
    n_iter_no_change: int = 10
    balance_classes: bool = BALANCE_CLASSES
    calibrate: bool = CALIBRATE
    calibration_fraction: float = CALIBRATION_FRACTION
    seed: int = 0

    def validate(self) -> None:
        for name in ("classifier_hidden", "regressor_hidden"):
            v = getattr(self, name)
            if not v or any((not isinstance(h, int)) or h < 1 for h in v):
                raise ConfigError(f"parameter '{name}' must be a list of positive integers, got {v!r}")
        check_fitting(self)
        if not 0 < self.validation_fraction < 0.5:
            raise ConfigError("parameter 'validation_fraction' must be in (0, 0.5)")


@register("mlp")
class MLPDecoder(SklearnDecoder):
    """An MLP decoder for one granularity; ``decode`` works one window at a time."""

    name = "mlp"
    config_class = MLPConfig

    def _estimator(self):
        c = self.config
        common = dict(activation="relu", solver="adam", alpha=c.alpha, learning_rate_init=c.learning_rate_init,
                      max_iter=c.max_iter, early_stopping=True, validation_fraction=c.validation_fraction,
                      n_iter_no_change=c.n_iter_no_change, random_state=c.seed)
        if self.granularity is Granularity.CONTINUOUS:
            return make_pipeline(StandardScaler(), MLPRegressor(hidden_layer_sizes=c.regressor_hidden, **common))
        return make_pipeline(StandardScaler(), MLPClassifier(hidden_layer_sizes=c.classifier_hidden, **common))
