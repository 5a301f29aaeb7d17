"""Property-based: every file reader fed its own valid file cut short, with bytes flipped, a span
overwritten or bytes inserted (issue 39). It reads the file or raises its own error, which names the
file; nothing else escapes (no IndexError, MemoryError, struct.error ... from the library underneath).

Readers: XDF and SNIRF recordings, the demonstration pairs file, learner checkpoints (MCAP bags:
tests/recording/test_bag_mutations.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from neuroloop_nodes.data.features import DEFAULT_SPEC
from neuroloop_nodes.sources.files import RecordingError, read_snirf, read_xdf
from tests.sources.test_files import PAIRS, _write_snirf
from tests.sources.xdf_writer import write_xdf

SETTINGS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
CH = list(DEFAULT_SPEC.channels)


@st.composite
def mutations(draw, size: int):
    """(kind, position, payload): how one valid file is damaged."""
    kind = draw(st.sampled_from(["cut", "flip", "overwrite", "insert"]))
    pos = draw(st.integers(0, max(size - 1, 0)))
    payload = draw(st.binary(min_size=1, max_size=64))
    return kind, pos, payload


def mutate(data: bytes, m) -> bytes:
    kind, pos, payload = m
    if kind == "cut":
        return data[:pos]
    if kind == "flip":
        b = bytearray(data)
        for i, p in enumerate(payload):
            b[(pos + 997 * i) % len(b)] ^= p | 1  # never a no-op
        return bytes(b)
    if kind == "overwrite":
        return data[:pos] + payload + data[pos + len(payload):]
    return data[:pos] + payload + data[pos:]


def _times_values(n=120):
    t = 1000.0 + np.arange(n) / DEFAULT_SPEC.sample_rate_hz
    v = np.random.default_rng(0).normal(size=(n, len(CH)))
    return t, v


@pytest.fixture(scope="module")
def originals(tmp_path_factory):
    d = tmp_path_factory.mktemp("originals")
    t, v = _times_values()
    write_xdf(d / "s.xdf", [{"name": "Imagent", "type": "NIRS", "labels": CH, "times": t, "values": v},
                            {"name": "TaskMarkers", "type": "Markers", "times": [t[5]], "values": ["grasp"]}])
    _write_snirf(d / "s.snirf", t, v * 1e-6)
    import yaml

    (d / "map.yaml").write_text(yaml.safe_dump({"channels": {c: f"{p} {k}" for c, (p, k) in PAIRS.items()}}))
    from neuroloop_nodes.agent.demos import expert_demonstrations
    from neuroloop_nodes.data.pairs_file import save_pairs

    save_pairs(d / "demos.npz", expert_demonstrations(2, "ternary", seed=0, max_episode_steps=6), key={"k": 1})
    return d


def _damaged(originals, tmp_path, name: str, m) -> Path:
    out = tmp_path / f"damaged_{name}"
    out.write_bytes(mutate((originals / name).read_bytes(), m))
    return out


@SETTINGS
@given(data=st.data())
def test_a_damaged_xdf_reads_or_is_a_recording_error(originals, tmp_path, data):
    m = data.draw(mutations((originals / "s.xdf").stat().st_size))
    p = _damaged(originals, tmp_path, "s.xdf", m)
    try:
        rec = read_xdf(p)
    except RecordingError as exc:
        assert p.name in str(exc)
    else:
        assert rec.values.shape[1] == len(CH) and np.all(np.diff(rec.times) > 0)


@SETTINGS
@given(data=st.data())
def test_a_damaged_snirf_reads_or_is_a_recording_error(originals, tmp_path, data):
    m = data.draw(mutations((originals / "s.snirf").stat().st_size))
    p = _damaged(originals, tmp_path, "s.snirf", m)
    try:
        rec = read_snirf(p, originals / "map.yaml")
    except RecordingError as exc:
        assert p.name in str(exc)
    else:
        assert rec.values.shape[1] == len(CH)


@SETTINGS
@given(data=st.data())
def test_a_damaged_demonstrations_file_reads_or_is_a_pairs_file_error(originals, tmp_path, data):
    from neuroloop_nodes.data.pairs_file import PairsFileError, load_pairs

    m = data.draw(mutations((originals / "demos.npz").stat().st_size))
    p = _damaged(originals, tmp_path, "demos.npz", m)
    try:
        key, pairs = load_pairs(p)
    except PairsFileError as exc:
        assert p.name in str(exc)
    else:
        assert all(ep.n_steps == len(ep.actions) for ep, _ in pairs)


@SETTINGS
@given(data=st.data())
def test_a_damaged_checkpoint_reads_or_is_one_sentence(tmp_path_factory, tmp_path, data):
    import torch

    from neuroloop_nodes.agent.learner import CHECKPOINT_FORMAT, Learner

    src = tmp_path_factory.getbasetemp() / "ckpt.pt"
    if not src.exists():
        torch.save({"format": CHECKPOINT_FORMAT, "config": {"seed": 1}, "agent": {"w": torch.arange(50.0)},
                    "rng": np.random.default_rng(0).bit_generator.state}, src)
    raw = src.read_bytes()
    p = tmp_path / "damaged.pt"
    p.write_bytes(mutate(raw, data.draw(mutations(len(raw)))))
    try:
        Learner.read_checkpoint(p)
    except ValueError as exc:
        assert p.name in str(exc) and "weights_only=False" not in str(exc)
