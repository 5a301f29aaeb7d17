"""Shrinkage LDA decoders (registered as "lda"): the linear baseline BCI practitioners start from.

Binary and ternary: scikit-learn's ``LinearDiscriminantAnalysis`` with the
Ledoit-Wolf shrinkage estimate of the covariance (``solver="lsqr",
shrinkage="auto"``), which stays well-conditioned with 48 correlated
features and a few thousand windows; continuous: ``RidgeCV``. Everything
else (standardised features, class balancing, temperature-scaled
confidence on held-out participants, artifacts, the per-session
normaliser) is the MLP decoder's, so the two are interchangeable
everywhere a decoder is named (``decoder: lda``).

Measured on the default synthetic passive set (leave one participant out,
docs/results/decoders): binary macro-F1 0.774 against the MLP's 0.754,
ternary 0.522 against 0.484, and it trains in well under a second.
"""

from __future__ import annotations

from dataclasses import dataclass

from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.linear_model import RidgeCV
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from neuroloop_nodes.configbase import ConfigError, ConfigSection
from neuroloop_nodes.decoders.registry import register
from neuroloop_nodes.decoders.sklearn_decoder import (BALANCE_CLASSES, CALIBRATE, CALIBRATION_FRACTION, SklearnDecoder,
                                                      check_fitting)
from neuroloop_nodes.types import Granularity


@dataclass
class LDAConfig(ConfigSection):
    """Shrinkage LDA hyper-parameters (the fields SklearnDecoder.fit reads, plus the shrinkage)."""

    shrinkage: str = "auto"  # "auto" (Ledoit-Wolf) or a number in [0, 1] as a string
    balance_classes: bool = BALANCE_CLASSES
    calibrate: bool = CALIBRATE
    calibration_fraction: float = CALIBRATION_FRACTION
    seed: int = 0

    def validate(self) -> None:
        if self.shrinkage != "auto":
            try:
                v = float(self.shrinkage)
            except ValueError:
                v = -1.0
            if not 0.0 <= v <= 1.0:
                raise ConfigError(f"parameter 'shrinkage' must be 'auto' or a number in [0, 1], got {self.shrinkage!r}")
        check_fitting(self)


@register("lda")
class LDADecoder(SklearnDecoder):
    """Shrinkage LDA (classes) or ridge regression (continuous error) for one granularity."""

    name = "lda"
    config_class = LDAConfig

    def _estimator(self):
        if self.granularity is Granularity.CONTINUOUS:
            return make_pipeline(StandardScaler(), RidgeCV(alphas=(0.1, 1.0, 10.0, 100.0, 1000.0)))
        s = self.config.shrinkage
        return make_pipeline(StandardScaler(),
                             LinearDiscriminantAnalysis(solver="lsqr", shrinkage="auto" if s == "auto" else float(s)))
