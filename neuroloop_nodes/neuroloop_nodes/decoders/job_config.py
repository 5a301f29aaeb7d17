"""The settings of ``./nl decoders evaluate``, ``train`` and ``info``: sections whose fields are
the commands' options (``configbase.add_config_options``), so no option restates a default by hand."""

from __future__ import annotations

from dataclasses import dataclass

from neuroloop_nodes.configbase import ConfigSection, check_choice, check_range
from neuroloop_nodes.defaults import (CALIBRATION_SESSION_FRACTION, DECODER, INTERACTION_TASK, NORMALISER,
                                      WINDOW_STRIDE_SAMPLES, XDF_STREAM)
from neuroloop_nodes.types import INTERACTION_TASKS

__all__ = ["DecoderJobConfig", "LABEL_SOURCES", "NORMALISERS", "RecordingLabelsConfig", "SCHEMES"]

SCHEMES = ("lopo", "loso", "episode")
NORMALISERS = ("none", "session_causal")
LABEL_SOURCES = ("markers", "csv")


@dataclass
class DecoderJobConfig(ConfigSection):
    """Which windows, which decoder, which cross-validation."""

    task: str = INTERACTION_TASK  # the interaction task's sessions: passive (watching), active or pooled
    # cross-validation: lopo leaves one participant out (a dataset's default), loso one session (--recordings'
    # default), episode 5 folds of episodes; empty: the input's default
    scheme: str = ""
    stride: int = WINDOW_STRIDE_SAMPLES  # window stride in 5.2 Hz samples
    decoder: str = DECODER  # the registered decoder to evaluate or train: mlp or lda
    normaliser: str = NORMALISER  # label-free per-session feature normalisation: none or session_causal (data/features.py)
    calibration_fraction: float = CALIBRATION_SESSION_FRACTION  # (evaluate, calibrated) each session's first share fitted on

    def validate(self) -> None:
        check_choice("task", self.task, tuple(INTERACTION_TASKS))
        if self.scheme:
            check_choice("scheme", self.scheme, SCHEMES)
        check_range("stride", self.stride, 1)
        check_choice("decoder", self.decoder, ("mlp", "lda"))
        check_choice("normaliser", self.normaliser, NORMALISERS)
        check_range("calibration_fraction", self.calibration_fraction, 0.0, 1.0, lo_open=True, hi_open=True)


@dataclass
class RecordingLabelsConfig(ConfigSection):
    """(--recordings) Where the recordings' channels and labels come from."""

    # the channel map YAML: which channel feeds each feature channel; its names are the montage
    # (./nl inspect FILE --map-template); a SNIRF recording needs one
    channel_map: str = ""
    # labels from the recording's markers / SNIRF stim (markers), or from <recording stem>.labels.csv (csv: time,label)
    labels: str = "markers"
    label_delay_s: float = 0.0  # a window takes the label this long before its end
    label_max_age_s: float = 2.0  # ... if that label is at most this much older
    xdf_stream: str = XDF_STREAM  # the XDF NIRS stream's name (empty: the file's one NIRS stream)

    RENAMED = {"delay_s": "label_delay_s"}  # the name the artifact records it under

    def validate(self) -> None:
        check_choice("labels", self.labels, LABEL_SOURCES)
        check_range("label_delay_s", self.label_delay_s, 0.0, hint="the label before the window's end: the haemodynamic delay")
        check_range("label_max_age_s", self.label_max_age_s, 0.0, lo_open=True)
