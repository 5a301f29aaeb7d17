"""Sweep description (YAML) and its expansion into trials.

A sweep file::

    name: small                       # the study's name (results go under <out>/<name>)
    description: free text
    seeds: [0, 1, 2]                  # or an int n = seeds 0..n-1
    base:                             # LearnerConfig keys (nested), shared by every trial
      total_steps: 30000
      schedule: {unit: steps, every: 100, gradient_steps: 40}
    dataset:                          # where the demonstrations come from (one of):
      synthetic: {n_passive: 4, ...}  #   generate a SyntheticConfig dataset once per sweep
      # dir: /path/to/fNIRS2RL        #   a dataset directory (real layout)
      # expert: {n_episodes: 40}      #   scripted-expert rollouts, synthetic feedback (smoke tests)
    decode_seed: 0                    # seed of the cross-fitted decoders (decoded once per task x granularity)
    defaults: {granularity: ternary, task: passive, noise_tau: 0.0, finetune_threshold: 0.0, beta: 1.0,
               labels: decoded}
    studies:                          # each a grid (scalar or list per factor); the union is run
      main:     {condition: [baseline, q_augmentation], granularity: [binary, ternary], task: [passive, active]}
      noise:    {condition: q_augmentation, noise_tau: [0.0, 0.2, 0.4]}
      controls: {condition: q_augmentation, labels: [oracle, shuffled]}
      fast:     {condition: baseline, set: {schedule.gradient_steps: 20}}   # `set`: dotted LearnerConfig keys
      rates:    {condition: baseline, schedule.every: [2, 4]}   # a dotted key is a setting too; a list, an axis
      arms:     {condition: q_augmentation, feedback.mode: [decoded, shuffled]}   # = online_feedback
      few:      {condition: none, seeds: [0]}   # a study's own seeds (default: the sweep's)
    noise_floor:                      # the same configuration repeated with other seeds
      condition: baseline
      task: [passive]
      replicates: 1                   # replicate r runs seed + r * seed_offset
      seed_offset: 1000
    closed_loop:                      # who watches the trials with online_feedback (loop.feedback.ClosedLoopConfig;
                                      #   credit, spread_steps: their feedback.credit, feedback.spread_steps)
      participant: "005"              #   and decoder: an artifact (default: a per-participant calibrated-LDA
      participant_model: causal       #   bundle fitted once per sweep on its dataset)

Factors: condition, labels, granularity, task, noise_tau, finetune_threshold,
beta (sets beta_reward, beta_priority and beta_q alike; each condition uses
only its own), online_feedback (none: the trainer alone; decoded, shuffled,
constant, oracle: the trial's feedback.mode, the closed loop of loop/feedback.py, the simulated
participant's decoded windows as online feedback under that label control). Each factor may be
spelt by the dotted key it sets (FACTOR_KEYS: ``feedback.mode`` for online_feedback,
``augmentation.condition`` for condition, ...); any other dotted LearnerConfig key in a study is a
setting as under ``set``, a list of values a grid axis of it. A factor a condition ignores is dropped
before expansion, so
Baseline (no neural signal) is not multiplied by granularity, noise or beta,
pure online (``none``) by nothing but the seed, and oracle labels not by
noise. The union of the studies is deduplicated on the resolved
configuration; a trial belongs to every study that produced it.

Run names are a function of the trial's own factors only, so adding a
study never renames (or reruns) a finished trial::

    q_augmentation-ternary-passive-tau0.2-ft0-beta1-s0
    q_augmentation+shuffled-ternary-passive-tau0-ft0-beta1-s1
    q_augmentation+constant+online-decoded-continuous-passive-tau0-ft0-beta1-s3
    baseline-active-ft0.5-s2        none-s0        baseline-passive-ft0-rep1-s1000
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


from neuroloop_nodes.agent.config import (AUGMENTATION_CONDITIONS, FEEDBACK_MODES, LABEL_SOURCES, FeedbackConfig,
                                          LearnerConfig)
from neuroloop_nodes.configbase import ConfigError, load_yaml_mapping
from neuroloop_nodes.defaults import GRANULARITY, INTERACTION_TASK, LABELS
from neuroloop_nodes.loop.feedback import ClosedLoopConfig
from neuroloop_nodes.types import GRANULARITIES, INTERACTION_TASKS

__all__ = ["FACTORS", "Trial", "SweepSpec", "applicable_factors", "load_sweep", "fmt_num"]

FACTORS = ("condition", "labels", "granularity", "task", "noise_tau", "finetune_threshold", "beta", "online_feedback")
DEFAULT_FACTORS: dict[str, Any] = dict(condition="baseline", labels=LABELS, granularity=GRANULARITY,
                                       task=INTERACTION_TASK, noise_tau=0.0, finetune_threshold=0.0, beta=1.0,
                                       online_feedback="none")
# the trial's feedback.mode: the closed loop (loop/feedback.py) with this label control on the simulated
# participant's decoded windows; "none" (feedback.mode off): the trainer alone, no participant watching
ONLINE_FEEDBACK = ("none", *FEEDBACK_MODES[1:])
# A factor may be given by the dotted key it sets (`feedback.mode: [decoded, shuffled]` is the factor
# online_feedback); any other dotted key in a study is a setting as under `set`, a list of values an axis
FACTOR_KEYS = {"augmentation.condition": "condition", "augmentation.labels": "labels",
               "demos.granularity": "granularity", "demos.task": "task", "demos.noise_tau": "noise_tau",
               "demos.finetune_threshold": "finetune_threshold", "feedback.mode": "online_feedback"}
# the closed_loop section's keys that are the online trials' feedback rules (FeedbackConfig), not the participant's
FEEDBACK_RULES = ("credit", "spread_steps")
CHOICES = {"condition": AUGMENTATION_CONDITIONS, "labels": LABEL_SOURCES,
           "granularity": GRANULARITIES, "task": INTERACTION_TASKS, "online_feedback": ONLINE_FEEDBACK}
NUMERIC = {"noise_tau": (0.0, 1.0), "finetune_threshold": (0.0, 1.0), "beta": (1e-9, 100.0)}
TOP_KEYS = {"name", "description", "seeds", "base", "dataset", "decode_seed", "defaults", "studies", "noise_floor",
            "closed_loop", "tensorboard"}
# TensorBoard in the trials: "auto" as the committed studies ran (on without online feedback, off with
# it, whose runs were made without); "on"/"off": every arm alike, so arms compare at equal instrumentation
TENSORBOARD = ("auto", "on", "off")
DATASET_KINDS = ("synthetic", "dir", "expert")
# Settings added after trials were finished: at these defaults they leave a trial's configuration hash
# as it was, so a sweep extended with a study does not run again what it already finished.
HASH_NEUTRAL_DEFAULTS = {("augmentation", "online_centring"): "all_steps",
                         ("augmentation", "online_window_episodes"): 100,
                         # condition label_model's settings (0c12a39): at their defaults a trial's hash is as before
                         ("augmentation", "beta_label_model"): 1.0, ("augmentation", "label_model_hidden"): [256, 256],
                         ("augmentation", "label_model_demos"): False, ("augmentation", "label_model_fit"): "update_batch",
                         ("augmentation", "label_model_decay_steps"): 0, ("demos", "episodes"): 0}


def applicable_factors(condition: str, labels: str = LABELS) -> tuple[str, ...]:
    """The factors that change what a trial of this condition computes."""
    if condition == "none":  # pure online: no demonstrations at all
        return ("condition",)
    if condition == "baseline":  # demonstrations without neural signal
        return ("condition", "task", "finetune_threshold")
    out = ["condition", "labels", "granularity", "task", "finetune_threshold", "beta", "online_feedback"]
    if labels != "oracle":  # oracle = ground truth; decoder noise does not reach it
        out.insert(4, "noise_tau")
    return tuple(out)


def fmt_num(x: float) -> str:
    """Short, stable number formatting for names: 0.0 -> 0, 0.25 -> 0.25, 1e-4 -> 0.0001."""
    s = f"{float(x):.6f}".rstrip("0").rstrip(".")
    return s if s not in ("", "-0") else "0"


@dataclass(frozen=True)
class Trial:
    """One run: factors (None = not applicable), seed, replicate index, extra overrides."""

    name: str
    factors: tuple[tuple[str, Any], ...]
    seed: int
    replicate: int = 0
    overrides: tuple[tuple[str, Any], ...] = ()
    studies: tuple[str, ...] = ()
    config: dict = field(default_factory=dict, compare=False, hash=False, repr=False)
    # the closed loop's feedback arm ("none": the trainer alone), its learner config's feedback.mode
    online_feedback: str = field(default="none", compare=False, hash=False)

    @property
    def f(self) -> dict[str, Any]:
        return dict(self.factors)

    @property
    def base_seed(self) -> int:
        """The seed this trial pairs with (a replicate's seed minus its offset)."""
        return int(self.config.get("_base_seed", self.seed))

    @property
    def config_hash(self) -> str:
        cfg = {k: (dict(v) if isinstance(v, dict) else v) for k, v in self.config.items()}
        # hashed as the config dict once carried it, so finished trials stay finished: feedback.mode as
        # augmentation.online_labels, its rules as the closed_loop section they come from (not hashed)
        mode = (cfg.pop("feedback", None) or {}).get("mode", FEEDBACK_MODES[0])
        cfg["augmentation"] = {**cfg.get("augmentation", {}), "online_labels": mode if mode != FEEDBACK_MODES[0] else ""}
        if self.online_feedback != "none":
            cfg["_online_feedback"] = self.online_feedback
        for (section, key), default in HASH_NEUTRAL_DEFAULTS.items():
            if cfg.get(section, {}).get(key, default) == default:
                cfg.get(section, {}).pop(key, None)
        return hashlib.sha1(json.dumps(cfg, sort_keys=True, default=str).encode()).hexdigest()[:16]

    def learner_config(self, dataset_dir: str = "") -> LearnerConfig:
        data = json.loads(json.dumps({k: v for k, v in self.config.items() if not k.startswith("_")}))
        if dataset_dir and data["demos"]["source"] == "dataset":
            data["demos"]["dataset_dir"] = str(dataset_dir)
        return LearnerConfig.from_dict(data)

    def row(self) -> dict[str, Any]:
        """Flat description (for the manifest and for joining with results)."""
        d = {"trial": self.name, **{k: v for k, v in self.factors}, "seed": self.seed,
             "base_seed": self.base_seed, "replicate": self.replicate, "studies": ",".join(self.studies),
             "overrides": json.dumps(dict(self.overrides), sort_keys=True) if self.overrides else "",
             "total_steps": int(self.config.get("total_steps", 0)),
             "eval_every_steps": int(self.config.get("eval", {}).get("every_steps", 0))}
        return d


def _as_list(v) -> list:
    return list(v) if isinstance(v, (list, tuple)) else [v]


def _check_factor(where: str, key: str, value) -> Any:
    if key == "online_feedback" and value in (FEEDBACK_MODES[0], False):  # feedback.mode's off (YAML: false)
        return "none"  # the factor's own word for it, in the committed trials' names and hashes
    if key in CHOICES:
        if value not in CHOICES[key]:
            raise ConfigError(f"{where}.{key}: must be one of {list(CHOICES[key])}, got {value!r}")
        return value
    lo, hi = NUMERIC[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= float(value) <= hi:
        raise ConfigError(f"{where}.{key}: must be a number in [{lo:g}, {hi:g}], got {value!r}")
    return float(value)


@dataclass
class SweepSpec:
    name: str
    description: str = ""
    seeds: tuple[int, ...] = (0, 1, 2)
    base: dict = field(default_factory=dict)
    dataset: dict = field(default_factory=lambda: {"expert": {"n_episodes": 40}})
    decode_seed: int = 0
    defaults: dict = field(default_factory=lambda: dict(DEFAULT_FACTORS))
    studies: dict = field(default_factory=dict)
    noise_floor: dict | None = None
    closed_loop: dict | None = None  # loop.feedback.ClosedLoopConfig keys (decoder: an artifact), credit, spread_steps
    tensorboard: str = "auto"  # TENSORBOARD
    source: str = ""  # the file it came from

    # -- loading ---------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, d: dict, source: str = "") -> "SweepSpec":
        if not isinstance(d, dict):
            raise ConfigError(f"{source or 'sweep'}: a sweep must be a mapping, got {type(d).__name__}")
        unknown = sorted(set(d) - TOP_KEYS)
        if unknown:
            raise ConfigError(f"{source or 'sweep'}: unknown key(s) {unknown}; valid: {sorted(TOP_KEYS)}")
        if not d.get("name") or not str(d["name"]).replace("-", "").replace("_", "").isalnum():
            raise ConfigError(f"{source or 'sweep'}: 'name' must be a non-empty [A-Za-z0-9_-] string, got {d.get('name')!r}")
        seeds = d.get("seeds", 3)
        seeds = tuple(range(seeds)) if isinstance(seeds, int) else tuple(int(s) for s in _as_list(seeds))
        if not seeds or len(set(seeds)) != len(seeds):
            raise ConfigError(f"{source}: 'seeds' must be a positive int or a list of distinct ints, got {d.get('seeds')!r}")
        defaults = dict(DEFAULT_FACTORS)
        for k, v in (d.get("defaults") or {}).items():
            if k not in FACTORS:
                raise ConfigError(f"{source}: defaults.{k}: unknown factor; factors: {list(FACTORS)}")
            defaults[k] = _check_factor("defaults", k, v)
        dataset = d.get("dataset") or {"expert": {"n_episodes": 40}}
        if not isinstance(dataset, dict) or len(dataset) != 1 or next(iter(dataset)) not in DATASET_KINDS:
            raise ConfigError(f"{source}: 'dataset' must have exactly one of {list(DATASET_KINDS)}, got {dataset!r}")
        studies = d.get("studies") or {}
        if not studies:
            raise ConfigError(f"{source}: 'studies' must name at least one study")
        spec = cls(name=str(d["name"]), description=str(d.get("description", "")), seeds=seeds,
                   base=dict(d.get("base") or {}), dataset=dataset, decode_seed=int(d.get("decode_seed", 0)),
                   defaults=defaults, studies=dict(studies), noise_floor=d.get("noise_floor"),
                   closed_loop=d.get("closed_loop"), tensorboard=str(d.get("tensorboard", "auto")).lower(),
                   source=source)
        if spec.tensorboard not in TENSORBOARD:  # YAML reads a bare on/off as a bool
            spec.tensorboard = {"true": "on", "false": "off"}.get(spec.tensorboard, spec.tensorboard)
        if spec.tensorboard not in TENSORBOARD:
            raise ConfigError(f"{source or spec.name}: tensorboard must be one of {list(TENSORBOARD)}, "
                              f"got {d.get('tensorboard')!r}")
        spec.base_config()  # validate the base early, with the file name
        spec.closed_loop_config()
        spec.trials()  # validate every study
        return spec

    def base_config(self) -> LearnerConfig:
        try:
            return LearnerConfig.from_dict(self.base)
        except ConfigError as exc:
            raise ConfigError(f"{self.source or self.name}: base: {exc}") from exc

    def closed_loop_config(self) -> ClosedLoopConfig:
        """The participant of the trials with online feedback (the ``closed_loop`` section, less ``decoder``,
        which the runner resolves, and the feedback rules)."""
        if self.closed_loop is not None and not isinstance(self.closed_loop, dict):
            raise ConfigError(f"{self.source or self.name}: closed_loop must be a mapping, got {self.closed_loop!r}")
        section = {k: v for k, v in (self.closed_loop or {}).items()
                   if k not in ("decoder", "dataset", *FEEDBACK_RULES)}
        if "dataset" in (self.closed_loop or {}):
            raise ConfigError(f"{self.source or self.name}: closed_loop.dataset: the participant comes from the sweep's "
                              "own dataset (the top-level 'dataset')")
        try:
            self.feedback_rules()
            return ClosedLoopConfig.from_dict(section, where="closed_loop")
        except ConfigError as exc:
            raise ConfigError(f"{self.source or self.name}: {exc}") from exc

    def feedback_rules(self) -> dict:
        """The online trials' ``feedback`` keys from the closed_loop section (credit, spread_steps), checked."""
        rules = {k: v for k, v in (self.closed_loop or {}).items() if k in FEEDBACK_RULES}
        for k, v in rules.items():
            try:
                FeedbackConfig.from_dict({k: v})
            except ConfigError as exc:
                raise ConfigError(f"closed_loop.{k} (the online trials' feedback.{k}): {exc}") from exc
        return {f"feedback.{k}": v for k, v in rules.items()}

    # -- expansion -------------------------------------------------------------------------
    def _study_seeds(self, study: str, grid: dict) -> tuple[int, ...]:
        """A study's own ``seeds`` (a subset of the sweep's, e.g. fewer for controls), else the sweep's."""
        if "seeds" not in grid:
            return self.seeds
        raw = grid["seeds"]
        seeds = tuple(range(raw)) if isinstance(raw, int) else tuple(int(s) for s in _as_list(raw))
        if not seeds or len(set(seeds)) != len(seeds):
            raise ConfigError(f"{self.source}: studies.{study}.seeds must be a positive int or distinct ints, got {raw!r}")
        return seeds

    def _grid(self, study: str, grid: dict) -> list[tuple[dict, dict]]:
        where = f"{self.source + ': ' if self.source else ''}studies.{study}"
        if not isinstance(grid, dict):
            raise ConfigError(f"{where}: must be a mapping of factors, got {grid!r}")
        grid = dict(grid)
        for key, factor in FACTOR_KEYS.items():
            if key in grid:
                if factor in grid:
                    raise ConfigError(f"{where}: {key} and {factor} are one factor; give one")
                grid[factor] = grid.pop(key)
        settings = {k: _as_list(grid.pop(k)) for k in list(grid) if "." in k}  # ordinary dotted keys
        extra = {"set", "seeds"} | ({"replicates", "seed_offset"} if study == "noise_floor" else set())
        unknown = sorted(set(grid) - set(FACTORS) - extra)
        if unknown:
            raise ConfigError(f"{where}: unknown key(s) {unknown}; factors: {list(FACTORS)} (or the dotted keys they "
                              "set), any dotted LearnerConfig key, plus 'set' and 'seeds'")
        overrides = dict(grid.get("set") or {})
        twice = sorted(set(settings) & set(overrides))
        if twice:
            raise ConfigError(f"{where}: {twice} given both in 'set' and as a key of the study; give each once")
        if any(not v for v in settings.values()):
            raise ConfigError(f"{where}: {[k for k, v in settings.items() if not v]}: empty list")
        axes = {k: [_check_factor(where, k, v) for v in _as_list(grid.get(k, self.defaults[k]))] for k in FACTORS}
        for k, vals in axes.items():
            if not vals:
                raise ConfigError(f"{where}.{k}: empty list")
        out = []
        for combo in itertools.product(*(axes[k] for k in FACTORS)):
            f = dict(zip(FACTORS, combo))
            keep = applicable_factors(f["condition"], f["labels"])
            for values in itertools.product(*settings.values()):
                out.append(({k: (f[k] if k in keep else None) for k in FACTORS},
                            {**overrides, **dict(zip(settings, values))}))
        return out

    def trials(self) -> list["Trial"]:
        """The deduplicated trials, in a stable order (study order, then grid order, then seed)."""
        key = self.fingerprint()
        cached = getattr(self, "_trials_cache", None)
        if cached is None or cached[0] != key:
            self._trials_cache = (key, self._expand())
        return list(self._trials_cache[1])

    def _expand(self) -> list["Trial"]:
        plan: list[tuple[str, dict, dict, int, tuple]] = []  # (study, factors, overrides, replicate, seeds)
        for study, grid in self.studies.items():
            seeds = self._study_seeds(study, grid)
            plan += [(study, f, o, 0, seeds) for f, o in self._grid(study, grid)]
        nf = self.noise_floor
        if nf:
            reps = int(nf.get("replicates", 1))
            if reps < 1:
                raise ConfigError(f"{self.source}: noise_floor.replicates must be >= 1")
            seeds = self._study_seeds("noise_floor", nf)
            for f, o in self._grid("noise_floor", nf):
                plan += [("noise_floor", f, o, r, seeds) for r in range(reps + 1)]
        offset = int((nf or {}).get("seed_offset", 1000))
        base = self.base_config().to_dict()
        if base["feedback"]["mode"] != FEEDBACK_MODES[0]:
            raise ConfigError(f"{self.source}: base: feedback.mode is the factor online_feedback (give it in a study)")
        rules = self.feedback_rules()
        by_key: dict[str, Trial] = {}
        order: list[str] = []
        for study, f, o, rep, seeds in plan:
            for seed in seeds:
                s = seed + rep * offset
                cfg, online = _resolve(base, f, o, s, rules)
                cfg["_base_seed"] = seed
                if self.tensorboard != "auto":  # absent under auto: the committed trials' hashes stay
                    cfg["_tensorboard"] = self.tensorboard == "on"
                key = json.dumps({**cfg, "_online_feedback": online}, sort_keys=True)
                if key in by_key:
                    t = by_key[key]
                    if study not in t.studies:
                        by_key[key] = dataclasses.replace(t, studies=t.studies + (study,))
                    continue
                name = trial_name(f, s, rep, o)
                t = Trial(name=name, factors=tuple(f.items()), seed=s, replicate=rep,
                          overrides=tuple(sorted(o.items())), studies=(study,), config=cfg, online_feedback=online)
                by_key[key] = t
                order.append(key)
        trials = [by_key[k] for k in order]
        names = [t.name for t in trials]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:  # same factors but configs differ: only possible through conflicting `set`s
            raise ConfigError(f"{self.source}: trials {dup} have the same name but different configurations "
                              "(two studies `set` the same keys differently?)")
        return trials

    def summary(self) -> dict:
        ts = self.trials()
        cfg = self.base_config()
        per_study = {s: sum(1 for t in ts if s in t.studies) for s in list(self.studies) + (["noise_floor"] if self.noise_floor else [])}
        return {"name": self.name, "trials": len(ts), "seeds": list(self.seeds), "per_study": per_study,
                "env_steps_total": sum(int(t.config["total_steps"]) for t in ts),
                "total_steps_per_trial": cfg.total_steps}

    def to_dict(self) -> dict:
        d = {"name": self.name, "description": self.description, "seeds": list(self.seeds), "base": self.base,
             "dataset": self.dataset, "decode_seed": self.decode_seed, "defaults": self.defaults,
             "studies": self.studies}
        if self.noise_floor:
            d["noise_floor"] = self.noise_floor
        if self.closed_loop:
            d["closed_loop"] = self.closed_loop
        return d

    @property
    def needs_demos(self) -> bool:
        return any(t.f["condition"] != "none" for t in self.trials())

    def fingerprint(self) -> str:
        return hashlib.sha1(json.dumps(self.to_dict(), sort_keys=True, default=str).encode()).hexdigest()[:12]


def trial_name(f: dict, seed: int, replicate: int = 0, overrides: dict | None = None) -> str:
    head = f["condition"] + (f"+{f['labels']}" if f.get("labels") not in (None, "decoded") else "")
    if f.get("online_feedback") not in (None, "none"):
        head += f"+online-{f['online_feedback']}"
    parts = [head]
    for k in ("granularity", "task"):
        if f.get(k) is not None:
            parts.append(str(f[k]))
    for k, tag in (("noise_tau", "tau"), ("finetune_threshold", "ft"), ("beta", "beta")):
        if f.get(k) is not None:
            parts.append(tag + fmt_num(f[k]))
    if replicate:
        parts.append(f"rep{replicate}")
    if overrides:
        parts.append("o" + hashlib.sha1(json.dumps(overrides, sort_keys=True, default=str).encode()).hexdigest()[:6])
    parts.append(f"s{seed}")
    return "-".join(parts)


def _resolve(base: dict, f: dict, overrides: dict, seed: int, rules: dict | None = None) -> tuple[dict, str]:
    """The LearnerConfig dict of one trial (validated; non-applicable factors get canonical values) and
    its online feedback arm ("none": no closed loop); ``rules``: an online trial's feedback.* keys."""
    d = DEFAULT_FACTORS
    val = {k: (f[k] if f[k] is not None else d[k]) for k in FACTORS}
    if f["condition"] == "baseline" or f["condition"] == "none":
        val.update(labels=LABELS, granularity=GRANULARITY, noise_tau=0.0, beta=1.0)
    if f["condition"] == "none":
        val.update(task=INTERACTION_TASK, finetune_threshold=0.0)
    if val["labels"] == "oracle":
        val["noise_tau"] = 0.0
    o = {"seed": seed, "augmentation.condition": val["condition"], "augmentation.labels": val["labels"],
         "augmentation.beta_reward": val["beta"], "augmentation.beta_priority": val["beta"],
         "augmentation.beta_q": val["beta"], "demos.task": val["task"], "demos.granularity": val["granularity"],
         "demos.noise_tau": val["noise_tau"], "demos.finetune_threshold": val["finetune_threshold"],
         "demos.source": "none" if val["condition"] == "none" else "dataset", "demos.dataset_dir": ""}
    for k in overrides:
        if k == "demos.source" and overrides[k] == "none" and val["condition"] not in ("baseline", "none"):
            continue  # a use of the labels without demonstrations: what the labels alone are worth (issue 36)
        if k in o or k.split(".")[0] in ("seed",):
            raise ConfigError(f"`set` may not change {k!r}: it is a sweep factor; use the factor instead")
        if k.split(".")[0] == "feedback":
            raise ConfigError(f"`set` may not change {k!r}: feedback.mode is the factor online_feedback, "
                              f"{', '.join(FEEDBACK_RULES)} are the closed_loop section's")
    online = val["online_feedback"] if f["condition"] not in ("baseline", "none") else "none"
    if online != "none":
        o.update({"feedback.mode": online, **(rules or {})})
    o.update(overrides)
    return LearnerConfig.from_dict(base).with_overrides(o).to_dict(), online


def load_sweep(path: str | Path) -> SweepSpec:
    path = Path(path)
    return SweepSpec.from_dict(load_yaml_mapping(path, "sweep file"), source=str(path))
