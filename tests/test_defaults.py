"""Issue 38: one default per field. The package is parsed (no import): a configuration field's literal
default that is also the literal default of a same-named field or function parameter elsewhere is two
defaults that can drift apart. The repeats that predate this check are listed (KNOWN) and may only
shrink; a new one fails, naming both places. Shared values live in neuroloop_nodes/defaults.py."""

import ast
import collections
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "neuroloop_nodes" / "neuroloop_nodes"

# (name, repr(value)) repeated when this check was written (2026-12-23); remove an entry when it is unified
KNOWN = {
    ('artifact', "''"), ('bag', "''"), ('channel_map', "''"), ('condition', "''"), ('dataset_dir', "''"),
    ('decode_seed', '0'), ('decoder_artifact', "''"), ('depth', '1000'), ('episode_id', '0'),
    ('fsync', 'False'), ('level_noise', '0.0'), ('noise_tau', '0.0'), ('overwrite', 'False'), ('participant', "''"),
    ('publish_demonstrations', 'True'), ('rate', '1.0'), ('rate_factor', '1.0'), ('replicate', '0'),
    ('seed', '0'), ('source', "''"), ('source', "'dataset'"), ('source', "'online'"),
    ('synthetic', 'False'), ('tensorboard', 'True'), ('topics', "'all'"),
    ('train_dataset', "''"), ('train_exclude', "''"), ('window_stride', '1'),
}
UNIFIED = {("noise_eps", "0.2"), ("random_eps", "0.3"), ("n_episodes", "25"), ("eval_episodes", "25"),
           ("seed", "1000000"), ("eval_seed", "1000000"), ("env_id", "'FetchPickAndPlace-v4'"),
           ("max_episode_steps", "50"),
           # the loop-wide choices, the replay's alignment, the synthetic participants (issue 38, second round)
           ("decoder", "'mlp'"), ("member_decoder", "'mlp'"),
           ("fitting", "'crossfit'"),
           ("granularity", "'ternary'"),
           ("labels", "'decoded'"),
           ("task", "'passive'"), ("train_task", "'passive'"), ("interaction_task", "'passive'"),
           ("participant_drive", "'both'"), ("drive", "'both'"),
           ("sample_rate_hz", "5.2"), ("rate_hz", "5.2"),
           ("hrf_peak_s", "5.0"), ("label_strength", "1.8"), ("mistake_strength", "1.0"),
           ("feedback_timeout_s", "5.0"),
           ("max_lag_s", "0.5"), ("participants", "'all'"),
           ("participant_stride_steps", "10"), ("haemodynamic_delay_s", "5.0"),
           ("normaliser", "'none'"), ("xdf_stream", "''"),
           }  # defaults.py's values: never a literal default again


def literal_defaults():
    """(name, repr(value)) -> ["file:line kind"] over class fields and function parameters."""
    seen = collections.defaultdict(list)
    for f in sorted(PKG.rglob("*.py")):
        for node in ast.walk(ast.parse(f.read_text())):
            where = f"{f.relative_to(PKG)}:{getattr(node, 'lineno', 0)}"
            if isinstance(node, ast.ClassDef):
                for st in node.body:
                    if isinstance(st, ast.AnnAssign) and isinstance(st.target, ast.Name) and isinstance(st.value, ast.Constant):
                        seen[(st.target.id, repr(st.value.value))].append(f"{f.relative_to(PKG)}:{st.lineno} field")
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                a = node.args
                pos = a.args[len(a.args) - len(a.defaults):] if a.defaults else []
                for arg, d in list(zip(pos, a.defaults)) + list(zip(a.kwonlyargs, a.kw_defaults)):
                    if isinstance(d, ast.Constant) and d.value is not None:
                        seen[(arg.arg, repr(d.value))].append(f"{where} parameter")
    return seen


def test_no_new_literal_default_repeats_a_config_fields():
    seen = literal_defaults()
    repeated = {k: v for k, v in seen.items() if len(v) > 1 and any(x.endswith("field") for x in v)}
    new = {k: v for k, v in repeated.items() if k not in KNOWN}
    assert not new, "a literal default repeated (put it in one place, e.g. neuroloop_nodes/defaults.py):\n" + \
        "\n".join(f"  {k[0]} = {k[1]}: {', '.join(v)}" for k, v in sorted(new.items()))
    gone = sorted(k for k in KNOWN if k not in repeated)
    assert not gone, f"unified since: remove them from KNOWN: {gone}"


def test_the_unified_defaults_are_written_once():
    literal = {k: v for k, v in literal_defaults().items() if k in UNIFIED}
    assert not literal, f"a literal default where neuroloop_nodes/defaults.py holds the value: {literal}"
    text = (PKG / "defaults.py").read_text()
    assert "EVAL_SEED = 1_000_000" in text and "EXPLORATION_NOISE_EPS = 0.2" in text


def test_the_defaults_that_name_a_choice_are_one_of_its_values():
    """defaults.py imports nothing from the package, so a default that is an enum's or a choice list's
    value is a plain string there; it must stay one of them."""
    from neuroloop_nodes import defaults
    from neuroloop_nodes.agent.config import LABEL_SOURCES
    from neuroloop_nodes.decoders.crossfit import FITTING_MODES
    from neuroloop_nodes.decoders.registry import BUILTIN_MODULES
    from neuroloop_nodes.types import GRANULARITIES, INTERACTION_TASKS, PARTICIPANT_DRIVES

    assert defaults.DECODER in BUILTIN_MODULES
    assert defaults.FITTING in FITTING_MODES
    assert defaults.GRANULARITY in GRANULARITIES
    assert defaults.LABELS in LABEL_SOURCES
    assert defaults.INTERACTION_TASK in INTERACTION_TASKS
    assert defaults.PARTICIPANT_DRIVE in PARTICIPANT_DRIVES
