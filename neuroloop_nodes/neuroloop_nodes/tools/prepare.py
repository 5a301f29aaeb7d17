"""What `./nl up` does before it launches the graph: data and a decoder, if none given.

- a SYNTHETIC dataset in the fNIRS2RL layout (data/synthetic.py), unless
  ``--dataset`` names one: generator v3 (``synthetic_v3``) when the replay's simulated
  participant is ``participant_model: causal`` (the causal participant needs v3's physiology),
  otherwise generator v2 (``synthetic``);
- a decoder artifact, unless ``--decoder`` names one. With ``decoder: per_participant`` (the
  default run) a bundle with one model per participant, fitted as the offline fitting mode
  ``fitting`` in ``decoder_params`` says (``calibrated`` by default: the other participants plus
  the first 30 % of this participant's session; decoders/per_participant.py), so every
  participant can be replayed and none is decoded by a model that saw the window; with
  ``online_decoder=sequence`` in ``decoder_params`` (the default run) the simulated participant's
  windows go to that participant's calibration-session sequence decoder instead (decoders/routed.py).
  Otherwise one model trained on every participant except the ones the run replays;
- a run parameters file: the packaged loop.yaml (with each ``--overlay`` merged in, e.g.
  config/lsl.yaml for the live LSL path) with those paths filled in.
Prints the parameters file's path (the launcher's params_file argument).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import yaml

from neuroloop_nodes.agent.config import FeedbackConfig
from neuroloop_nodes.configbase import ConfigError, check_choice, check_range, load_yaml_mapping
from neuroloop_nodes.decoders.per_participant import BundleSpec
from neuroloop_nodes.decoders.registry import parse_decoder_params
from neuroloop_nodes.decoders.training import train_decoder_without, train_per_participant
from neuroloop_nodes.defaults import CALIBRATION_EPISODES, GRANULARITY, INTERACTION_TASK


def merge_params(base: dict, overlay: dict) -> dict:
    """``overlay``'s nodes and their ros__parameters over ``base``'s (new nodes added), key by key as ROS
    merges two parameters files: a nested mapping (``decoder_params``) is merged, not replaced."""
    out = {k: {"ros__parameters": dict((v or {}).get("ros__parameters") or {})} for k, v in base.items()}
    for node, section in overlay.items():
        params = out.setdefault(node, {"ros__parameters": {}})["ros__parameters"]
        for key, value in ((section or {}).get("ros__parameters") or {}).items():
            old = params.get(key)
            params[key] = {**old, **value} if isinstance(old, dict) and isinstance(value, dict) else value
    return out


@dataclass
class DefaultRunDecoder(BundleSpec):
    """``./nl up``'s ``decoder_params`` for decoder ``per_participant``: the bundle's, and what this step fits beside it."""

    # the simulated participant's windows: decoded by the bundle, or (sequence) by that participant's
    # calibration-session sequence decoder (decoders/routed.py)
    online_decoder: str = "bundle"
    calibration_episodes: int = CALIBRATION_EPISODES  # online_decoder sequence: robot episodes its session shows

    def validate(self) -> None:
        super().validate()
        check_choice("decoder_params.online_decoder", self.online_decoder, ("bundle", "sequence"))
        check_range("decoder_params.calibration_episodes", self.calibration_episodes, 1)


# Settings that became the loop-wide feedback section (issue 38): one setting where two nodes had to agree.
RENAMED = {("learner", "online_feedback"): "feedback.mode (off | decoded | ...) in the /** section",
           ("learner", "online_feedback_wait_s"): "feedback.wait_s",
           ("learner", "online_credit"): "feedback.credit",
           ("learner", "response_spread_steps"): "feedback.spread_steps",
           ("learner", "augmentation.online_labels"): "feedback.mode in the /** section",
           ("fnirs_replay", "simulated_participant"): "feedback.mode in the /** section (the participant watches "
                                                      "when it is not off)"}


def feedback_problem(params: dict) -> str:
    """The graph's online feedback is one loop-wide setting, ``feedback.mode`` in the ``/**`` section
    (docs/design.md 2a): the replay's participant watches and the learner waits for its windows when
    it is not off. A parameters file with the old per-node keys, or with ``feedback.mode`` in one
    node's section only, would leave them disagreeing silently; say so before anything starts."""
    for (node, key), now in RENAMED.items():
        if key in ((params.get(node) or {}).get("ros__parameters") or {}):
            return f"{node}.{key} is now {now}"
    for node, section in params.items():
        if node != "/**" and "feedback.mode" in ((section or {}).get("ros__parameters") or {}):
            return (f"{node}.feedback.mode: feedback.mode is loop-wide (the replay's participant and the learner "
                    "read it): give it in the /** section")
    try:
        FeedbackConfig.from_dict({"mode": feedback_mode(params)})
    except ConfigError as exc:
        return f"/**: {exc}"
    return ""


def feedback_mode(params: dict) -> str:
    """The run's loop-wide ``feedback.mode`` (off when not given)."""
    loop_wide = (params.get("/**") or {}).get("ros__parameters") or {}
    return loop_wide.get("feedback.mode", FeedbackConfig().mode)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="neuroloop-prepare", description=__doc__.splitlines()[0])
    ap.add_argument("--params", required=True, help="base ROS parameters file (loop.yaml)")
    ap.add_argument("--work", default="data", help="where generated data and decoders go")
    ap.add_argument("--dataset", help="an existing dataset directory (fNIRS2RL layout)")
    ap.add_argument("--decoder", help="an existing decoder artifact")
    ap.add_argument("--recording", help="a lab's own .snirf or .xdf session, streamed over LSL (with the lsl overlay) "
                    "into the decoder named by --decoder, trained on that montage (./nl decoders train --recordings)")
    ap.add_argument("--channel-map", default="", help="--recording's channel map (needed for SNIRF)")
    ap.add_argument("--run-dir", default=None, help="run directory (default from the params file)")
    ap.add_argument("--bag-dir", default=None, help="recorder output directory (default from the params file)")
    ap.add_argument("--out", required=True, help="write the run's parameters file here")
    ap.add_argument("--overlay", action="append", default=[],
                    help="a parameters file whose node sections override the base's, key by key (repeatable)")
    a = ap.parse_args(argv)
    params = node_sections(a.params, required=("fnirs_replay", "decoder", "learner", "recorder"))
    for path in a.overlay:
        params = merge_params(params, node_sections(path))
    replay = params["fnirs_replay"]["ros__parameters"]
    dec = params["decoder"]["ros__parameters"]
    problem = feedback_problem(params)
    if problem:
        print(f"[prepare] error: {problem}", file=sys.stderr)
        return 2
    loop_wide = (params.get("/**") or {}).get("ros__parameters", {})
    task = replay.get("interaction_task", loop_wide.get("interaction_task", INTERACTION_TASK))
    granularity = dec.get("granularity", loop_wide.get("granularity", GRANULARITY))
    if a.recording:
        return _own_recording(a, params)
    work = Path(a.work)
    # lazy: data.loader loads pandas; importing this module does not
    from neuroloop_nodes.data.loader import SYNTHETIC_MARKER, dataset_fingerprint

    # lazy: data.synthetic loads scipy and pandas; importing this module does not
    from neuroloop_nodes.data.synthetic import SyntheticConfig, generate_dataset

    causal = str(replay.get("participant_model", "recorded")) == "causal"
    preset, generator = (SyntheticConfig.v3, "v3") if causal else (SyntheticConfig, "v2")
    dataset = Path(a.dataset) if a.dataset else work / ("synthetic_v3" if causal else "synthetic")
    if not a.dataset and (dataset / SYNTHETIC_MARKER).exists():
        made_with = json.loads((dataset / SYNTHETIC_MARKER).read_text()).get("config") or {}
        today = preset().to_dict()
        # a key added since (e.g. "response") counts as its default, so an unchanged generator is not redone
        if {**today, **made_with} != today:  # an older generator's default: keep it, make the new one
            old = dataset.with_name(f"{dataset.name}.old-{dataset_fingerprint(dataset)}")
            print(f"[prepare] {dataset} was generated with another configuration than today's default; "
                  f"moved it to {old}", file=sys.stderr, flush=True)
            dataset.rename(old)
    if not a.dataset and not (dataset / SYNTHETIC_MARKER).exists():
        print(f"[prepare] generating the default SYNTHETIC dataset (generator {generator}) in {dataset} (15 passive "
              f"+ 13 active participants, 3-5 min each; a few minutes, once)", file=sys.stderr, flush=True)
        generate_dataset(dataset, preset(), progress=True, workers=None)
    # decoders are cached per dataset contents, not only its name
    data_tag = f"{dataset.name}-{dataset_fingerprint(dataset)[:8]}"
    artifact = a.decoder
    if not artifact and dec.get("decoder") == "per_participant":
        try:
            spec = DefaultRunDecoder.from_dict(parse_decoder_params(dec.get("decoder_params", "")),
                                               where="decoder_params")
        except ConfigError as exc:
            print(f"[prepare] error: decoder: {exc}", file=sys.stderr)
            return 2
        fitting, fraction, member = spec.fitting, spec.calibration_fraction, spec.member_decoder
        # no dot in the name: artifact paths drop their suffix (decoders/registry.py artifact_paths)
        tag = f"{fitting}{round(fraction * 100)}pct" if fitting == "calibrated" else fitting
        artifact = str(work / "decoders" / f"{data_tag}_{task}_{granularity}_{tag}_{member}_per_participant")
        if not Path(artifact + ".skops").exists():  # a .joblib of an earlier version is retrained, not unpickled
            try:
                train_per_participant(dataset, task, granularity, fitting, artifact, fraction, log=True,
                                      member_decoder=member)
            except ValueError as exc:
                print(f"[prepare] error: {exc}", file=sys.stderr)
                return 2
        if spec.online_decoder == "sequence" and feedback_mode(params) != "off":
            try:
                artifact = _routed(work, data_tag, dataset, task, granularity, artifact, replay, causal,
                                   spec.calibration_episodes)
            except (ConfigError, ValueError, FileNotFoundError) as exc:
                print(f"[prepare] error: {exc}", file=sys.stderr)
                return 2
            dec["decoder"] = "routed"
    if not artifact:
        replayed = [p.strip().zfill(3) for p in str(replay.get("participants", "all")).split(",")]
        # cached per dataset, task, granularity and held-out participants
        artifact = str(work / "decoders" / f"{data_tag}_{task}_{granularity}_without_{'-'.join(replayed)}")
        if not Path(artifact + ".skops").exists():
            held = set(replayed) if replayed != ["all"] else set()
            try:
                train_decoder_without(dataset, task, granularity, held, artifact, log=True)
            except ValueError as exc:
                print(f"[prepare] error: {exc}", file=sys.stderr)
                return 2
    replay["dataset_dir"] = str(dataset)
    dec["artifact"] = str(artifact)
    if replay.get("source") in ("xdf", "snirf", "lsl") and not replay.get("decoder_artifact"):
        replay["decoder_artifact"] = str(artifact)  # windows in its montage; a file of another unit is refused
    if "lsl_player" in params:  # the live path: the player streams the replayed participant's session
        player = params["lsl_player"].setdefault("ros__parameters", {})
        player["dataset_dir"] = str(dataset)
        first = str(replay.get("participants", "001")).split(",")[0].strip()
        player["participant"] = first.zfill(3) if first not in ("", "all") else player.get("participant", "001")
    return _write_params(a, params)


def _routed(work: Path, data_tag: str, dataset: Path, task: str, granularity: str, bundle: str, replay: dict,
            causal: bool, episodes: int) -> str:
    """The recorded windows' bundle beside the simulated participant's calibration-session sequence decoder
    (decoders/routed.py), both cached per dataset; returns the routed artifact's path."""
    # lazy: these load scikit-learn and MuJoCo; importing this module does not
    from neuroloop_nodes.decoders.registry import load_artifact
    from neuroloop_nodes.decoders.routed import RoutedDecoder
    from neuroloop_nodes.sources.calibration import CalibrationConfig, fit_watch_bundle

    if not causal or granularity != "continuous":
        raise ConfigError("decoder_params 'online_decoder=sequence' needs fnirs_replay.participant_model causal and "
                          f"granularity continuous (the sequence decoder reads the causal participant's continuous "
                          f"error), got {replay.get('participant_model', 'recorded')!r} and {granularity!r}")
    pid = str(replay.get("participant", "005")).zfill(3)
    delay = float(replay.get("haemodynamic_delay_s", 5.0))  # calibrated at the delay the credit rule attributes at
    seq = work / "decoders" / f"{data_tag}_{task}_{granularity}_watch_sequence3_{pid}_d{round(delay * 10)}_e{episodes}"
    if not (seq.with_suffix(".skops").exists() and seq.with_suffix(".json").exists()):  # a save cut short: again
        print(f"[prepare] fitting participant {pid}'s calibration-session sequence decoder ({episodes} robot episodes "
              f"watched, 3 lags, {delay:g} s delay; under a minute, once)", file=sys.stderr, flush=True)
        cal = CalibrationConfig(granularity=granularity, haemodynamic_delay_s=delay, episodes=episodes, participants=pid, task=task,
                                lags=3)
        fit_watch_bundle(dataset, cal, progress=True).save(seq, extra=cal.artifact_extra(dataset))
    routed = Path(f"{bundle}_routed_{seq.name}")
    if not routed.with_suffix(".json").exists():
        RoutedDecoder(load_artifact(bundle), load_artifact(seq), bundle, str(seq)).save(routed)
    return str(routed)


def _write_params(a, params: dict) -> int:
    """The run's directories filled in, the parameters file written; its path printed (the launcher's argument)."""
    if a.run_dir:
        params["learner"]["ros__parameters"]["run_dir"] = a.run_dir
    if a.bag_dir:
        params["recorder"]["ros__parameters"]["output_dir"] = a.bag_dir
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(yaml.safe_dump(params, sort_keys=False))
    print(out)
    return 0


def _own_recording(a, params: dict) -> int:
    """A lab's own recording on the live path: the player streams it through its channel map, the replay
    windows it in the decoder's montage and checks it against the decoder, which sets the loop's granularity.
    No dataset is made: a live stream brings no demonstrations."""
    # lazy: the registry loads numpy; importing this module does not
    from neuroloop_nodes.decoders.registry import read_artifact_meta

    if "lsl_player" not in params:
        print("[prepare] error: NEUROLOOP_RECORDING streams the recording over LSL, as a device would: run it with "
              "NEUROLOOP_SOURCE=lsl", file=sys.stderr)
        return 2
    if not a.decoder:
        print("[prepare] error: NEUROLOOP_RECORDING needs NEUROLOOP_DECODER: a decoder trained on this montage "
              "(./nl decoders train --recordings ... --out ARTIFACT; docs/guide.md)", file=sys.stderr)
        return 2
    if not Path(a.recording).is_file():
        print(f"[prepare] error: NEUROLOOP_RECORDING: no such file: {a.recording}", file=sys.stderr)
        return 2
    try:
        _, meta = read_artifact_meta(a.decoder)
    except (FileNotFoundError, ValueError) as exc:
        print(f"[prepare] error: NEUROLOOP_DECODER: {exc}", file=sys.stderr)
        return 2
    params["lsl_player"]["ros__parameters"].update(dataset_dir=str(a.recording), channel_map=str(a.channel_map))
    params["fnirs_replay"]["ros__parameters"]["decoder_artifact"] = str(a.decoder)
    dec = params["decoder"]["ros__parameters"]
    dec["artifact"], dec["decoder"] = str(a.decoder), str(meta.get("decoder", dec.get("decoder", "mlp")))
    if meta.get("decoder") != "per_participant":
        dec["decoder_params"] = ""
    params.setdefault("/**", {}).setdefault("ros__parameters", {})["granularity"] = str(meta.get("granularity"))
    print(f"[prepare] streaming {a.recording} over LSL into {a.decoder} ({meta.get('decoder')}, "
          f"{meta.get('granularity')}, montage {meta.get('feature_spec', {}).get('channels')})", file=sys.stderr)
    return _write_params(a, params)


def node_sections(path: str, required: tuple[str, ...] = ()) -> dict:
    """A ROS parameters file's node sections ({node: {ros__parameters: {...}}}), each checked."""
    doc = load_yaml_mapping(path, "parameters file")
    for node, section in doc.items():
        inner = section.get("ros__parameters") if isinstance(section, dict) else None
        if not isinstance(inner, dict):
            raise ConfigError(f"{path}: node section {node!r} must be a mapping with a 'ros__parameters' mapping "
                              f"(as in neuroloop_nodes/config/loop.yaml)")
    missing = [n for n in required if n not in doc]
    if missing:
        raise ConfigError(f"{path}: no node section {', '.join(map(repr, missing))}; a run's parameters file holds "
                          f"the sections of every node ({', '.join(required)}; see neuroloop_nodes/config/loop.yaml)")
    return doc


def cli(argv: list[str] | None = None) -> int:
    """``./nl up``'s prepare step: Ctrl-C is one line and exit 130, bad input one line and exit 2."""
    try:
        return main(argv)
    except ConfigError as exc:
        print(f"[prepare] error: {exc}", file=sys.stderr, flush=True)
        return 2
    except KeyboardInterrupt:
        print("[prepare] stopped (Ctrl-C). A dataset cut short has no SYNTHETIC_DATASET.json and a decoder no "
              ".skops: each is made again on the next ./nl up", file=sys.stderr, flush=True)
        return 130


if __name__ == "__main__":
    sys.exit(cli())
