"""One decoder per participant, chosen by each window's participant (registered as "per_participant").

Why: the loop replays every participant's demonstrations, and an honest decoder must meet each
one as a new person (``crossfit``) or after a short calibration (``calibrated``), exactly as the
offline fitting modes in decoders/crossfit.py do. One pooled model cannot: it would have seen
the windows it decodes. This bundle holds, per participant p, the model of p's fitting split
(the same ``fitting_split`` / ``fit_decoder`` as offline), plus in ``calibrated`` mode p's
out-of-participant model for the calibration part itself (a window that starts at or before
the calibration end of its session), so no window is decoded by a model trained on it.
A participant the bundle does not know gets a model trained on everyone in the bundle.

The decoder node calls ``decode_windows`` with each window's participant, session condition
and recording time; ``decode_batch`` (no participant known) uses the everyone model.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from neuroloop_nodes.configbase import ConfigError, ConfigSection, check_choice, check_range
from neuroloop_nodes.decoders.artifact import ArtifactError, dump_models, load_models, model_path
from neuroloop_nodes.decoders.registry import register
from neuroloop_nodes.defaults import (BUNDLE_FITTING, CALIBRATION_SESSION_FRACTION, CALIBRATION_WEIGHT, DECODER,
                                      WINDOW_STRIDE_SAMPLES)
from neuroloop_nodes.types import Granularity

# watch: fitted on calibration sessions of each participant watching the robot (sources/calibration.py)
FITTINGS = ("crossfit", "calibrated", "watch")


@dataclass
class BundleSpec(ConfigSection):
    """Decoder ``per_participant``'s ``decoder_params``: how each participant's member is fitted on a dataset."""

    # crossfit: on the other participants' windows; calibrated: those plus the first share of the participant's own
    # session (a lab's calibration block)
    fitting: str = BUNDLE_FITTING
    member_decoder: str = DECODER  # the registered decoder of each member: mlp or lda
    calibration_fraction: float = CALIBRATION_SESSION_FRACTION  # calibrated: that share of the participant's session

    def validate(self) -> None:
        check_choice("decoder_params.fitting", self.fitting, ("crossfit", "calibrated"))
        check_choice("decoder_params.member_decoder", self.member_decoder, ("mlp", "lda"))
        check_range("decoder_params.calibration_fraction", self.calibration_fraction, 0.0, 1.0, lo_open=True,
                    hi_open=True)


@dataclass
class Member:
    """What decodes participant ``participant``'s windows."""

    model: object  # the fitting split's model
    early: object | None = None  # calibrated: the out-of-participant model for the calibration part
    cal_end: dict[str, float] = field(default_factory=dict)  # session key (e.g. 001_RW) -> fNIRS time


@register("per_participant")
class PerParticipantDecoder:
    name = "per_participant"
    requires_artifact = True  # a bundle is trained from a dataset (./nl up's prepare step)

    def __init__(self, granularity: Granularity | str = Granularity.BINARY, fitting: str = BUNDLE_FITTING,
                 members: dict[str, Member] | None = None, everyone=None,
                 calibration_fraction: float = CALIBRATION_SESSION_FRACTION):
        if fitting not in FITTINGS:
            raise ValueError(f"fitting must be one of {list(FITTINGS)}, got {fitting!r}")
        self.granularity = Granularity(granularity)
        self.fitting = fitting
        self.members = members or {}
        self.everyone = everyone
        self.calibration_fraction = calibration_fraction
        self.trained_on = sorted(self.members)

    # what the decoder node reads off a decoder: the sub-models' input definition
    @property
    def _any(self):
        if self.everyone is None:
            raise RuntimeError("per_participant decoder is not trained; use fit_bundle() or load an artifact")
        return self.everyone

    @property
    def feature_spec(self):
        return self._any.feature_spec

    @property
    def normaliser(self):
        return self._any.normaliser

    @property
    def input_spec_id(self) -> str:
        return self._any.input_spec_id

    def decode_batch(self, x: np.ndarray):
        return self._any.decode_batch(x)

    def decode(self, x: np.ndarray):
        return self._any.decode(x)

    def decode_windows(self, x: np.ndarray, participants, sessions, start_times):
        """Decode features ``x`` (N, F); window i is participant[i]'s, of session key sessions[i]
        (``<participant>_<condition>``), starting at fNIRS time start_times[i]."""
        x = np.asarray(x)
        n = len(x)
        route = [self.model_for(p, s, t) for p, s, t in zip(participants, sessions, start_times)]
        out = None
        for model in {id(r): r for r in route}.values():
            idx = np.flatnonzero([r is model for r in route])
            part = model.decode_batch(x[idx])
            if out is None:
                out = [np.empty((n,) + a.shape[1:], a.dtype) for a in part]
            for o, a in zip(out, part):
                o[idx] = a
        if out is None:
            return self._any.decode_batch(x)
        return tuple(out)

    def model_for(self, participant: str, session: str, start_time: float):
        """The model that decodes this window (tests and reports)."""
        m = self.members.get(str(participant))
        if m is None:
            return self._any
        if m.early is not None and start_time <= m.cal_end.get(str(session), -np.inf):
            return m.early
        return m.model

    # ------------------------------------------------------------------ training
    @classmethod
    def fit_bundle(cls, ws, granularity: Granularity | str, fitting: str = BUNDLE_FITTING, decoder: str = DECODER,
                   calibration_fraction: float = CALIBRATION_SESSION_FRACTION,
                   calibration_weight: int = CALIBRATION_WEIGHT, seed: int = 0,
                   progress: bool = False) -> "PerParticipantDecoder":
        """Fit every participant's model on windows ``ws`` (a WindowSet) by the offline fitting splits."""

        # lazy: decoders.crossfit loads sklearn and scipy; importing this module does not
        from neuroloop_nodes.decoders.crossfit import fit_decoder, fitting_split
        # lazy: decoders.lda loads sklearn and scipy; importing this module does not
        from neuroloop_nodes.decoders.lda import LDAConfig
        # lazy: decoders.mlp loads sklearn and scipy; importing this module does not
        from neuroloop_nodes.decoders.mlp import MLPConfig

        if fitting not in FITTINGS:
            raise ValueError(f"fitting must be one of {list(FITTINGS)}, got {fitting!r}")
        g = Granularity(granularity)
        ws = ws.subset(np.isfinite(ws.labels[g.value]))
        participants = sorted(set(ws.participant.astype(str)))
        if len(participants) < 2:
            raise ValueError(f"a per-participant decoder needs at least 2 participants with labelled windows, "
                             f"got {participants}")
        kw = {"config": MLPConfig(seed=seed) if decoder == "mlp" else LDAConfig(seed=seed)}
        everyone = fit_decoder(ws, fitting_split(ws, participants[0], "in_sample"), g, decoder, **kw)
        members = {}
        for pid in tqdm(participants, desc=f"{fitting} {g.value} decoders", disable=not progress):
            cross = fit_decoder(ws, fitting_split(ws, pid, "crossfit"), g, decoder, **kw)
            if fitting == "crossfit":
                members[pid] = Member(cross)
                continue
            sp = fitting_split(ws, pid, "calibrated", calibration_fraction)
            cal = fit_decoder(ws, sp, g, decoder, calibration_weight, **kw)
            members[pid] = Member(cal, cross, dict(sp.cal_end))
        return cls(g, fitting, members, everyone, calibration_fraction)

    @classmethod
    def train_from_dataset(cls, dataset: str, task: str, granularity: str, params: dict) -> "PerParticipantDecoder":
        """What the decoder node's ``train_dataset`` does (decoders/registry.py build); ConfigError
        names the parameter."""
        # lazy: data.loader loads pandas; importing this module does not
        from neuroloop_nodes.data.loader import load_dataset
        # lazy: decoders.evaluation loads sklearn and scipy; importing this module does not
        from neuroloop_nodes.decoders.evaluation import dataset_windows

        spec = BundleSpec.from_dict(params, where="decoder_params")
        try:
            ws = dataset_windows(load_dataset(dataset, task), stride=WINDOW_STRIDE_SAMPLES)
            return cls.fit_bundle(ws, granularity, spec.fitting, spec.member_decoder,
                                  calibration_fraction=spec.calibration_fraction)
        except (FileNotFoundError, ValueError) as exc:
            raise ConfigError(f"parameter 'train_dataset' / 'decoder_params': {exc}") from None

    # ------------------------------------------------------------------ artifacts
    @staticmethod
    def parts_of(members: dict[str, Member], everyone) -> dict:
        """The bundle as plain parts: per member decoder its description (JSON) and its fitted parts."""
        def one(d):
            return None if d is None else {"describe": json.dumps(d.describe(), default=str), **d.model_parts()}

        return {"members": {p: {"model": one(m.model), "early": one(m.early), "cal_end": dict(m.cal_end)}
                            for p, m in members.items()},
                "everyone": one(everyone)}

    @staticmethod
    def _decoder_from(part, where: str):
        if part is None:
            return None
        # lazy: decoders.lda loads sklearn and scipy; importing this module does not
        from neuroloop_nodes.decoders.lda import LDADecoder
        # lazy: decoders.mlp loads sklearn and scipy; importing this module does not
        from neuroloop_nodes.decoders.mlp import MLPDecoder

        meta = json.loads(part["describe"])
        kinds = {"mlp": MLPDecoder, "lda": LDADecoder}
        if meta.get("decoder") not in kinds:
            raise ArtifactError(f"{where}: a member decoder is {meta.get('decoder')!r}; a bundle holds {sorted(kinds)}")
        return kinds[meta["decoder"]].from_parts(meta, part, where)

    # ------------------------------------------------------------------ artifacts
    def save(self, path: str | Path, extra: dict | None = None) -> Path:
        """<path>.skops (the models' fitted parts, decoders/artifact.py) and <path>.json (what they
        are, for people and the loader); returns the model file."""
        spec = self.feature_spec
        path = Path(path).with_suffix("")
        path.parent.mkdir(parents=True, exist_ok=True)
        dump_models(self.parts_of(self.members, self.everyone), model_path(path))
        meta = {
            "decoder": self.name,
            "granularity": self.granularity.value,
            "fitting": self.fitting,
            "calibration_fraction": self.calibration_fraction,
            "member_decoder": getattr(self.everyone, "name", "?"),
            "feature_spec": spec.to_dict(),
            "feature_spec_id": spec.spec_id,
            "input_spec_id": self.input_spec_id,
            "participants": {p: {"trained_on": list(getattr(m.model, "trained_on", [])),
                                 "calibration_end": m.cal_end,
                                 "calibration_part_trained_on": list(getattr(m.early, "trained_on", []))}
                             for p, m in self.members.items()},
        }
        meta.update(extra or {})
        path.with_suffix(".json").write_text(json.dumps(meta, indent=2, default=str))
        return model_path(path)

    @classmethod
    def load(cls, path: str | Path, feature_spec=None) -> "PerParticipantDecoder":
        # lazy: decoders.sklearn_decoder loads sklearn and scipy; importing this module does not
        from neuroloop_nodes.decoders.sklearn_decoder import read_checked_meta

        meta_path, mpath, meta = read_checked_meta(path, feature_spec)
        if meta.get("fitting") not in FITTINGS:
            raise ArtifactError(f"{meta_path}: field 'fitting' must be one of {list(FITTINGS)}, got {meta.get('fitting')!r}")
        blob = load_models(mpath)
        where = str(mpath)
        members = {p: Member(cls._decoder_from(m["model"], where), cls._decoder_from(m["early"], where),
                             dict(m["cal_end"])) for p, m in blob["members"].items()}
        return cls(meta["granularity"], meta["fitting"], members, cls._decoder_from(blob["everyone"], where),
                   float(meta.get("calibration_fraction", 0.3)))  # what artifacts without the key were fitted with
