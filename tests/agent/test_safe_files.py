"""Files a user may be handed load without running code: demonstration caches are plain arrays
(data/pairs_file.py) that round-trip exactly, and checkpoints load with torch's weights_only unpickler."""

import os
import pickle

import numpy as np
import pytest
import torch

from neuroloop_nodes.agent.demos import expert_demonstrations
from neuroloop_nodes.agent.learner import CHECKPOINT_FORMAT, Learner
from neuroloop_nodes.data.pairs_file import PairsFileError, load_pairs, save_pairs
from neuroloop_nodes.types import Feedback, Granularity

MARKER = "/tmp/neuroloop_pwned_by_a_pickle"


class _Boom:
    def __reduce__(self):
        return (os.system, (f"touch {MARKER}",))


@pytest.fixture(autouse=True)
def _no_marker():
    if os.path.exists(MARKER):
        os.unlink(MARKER)
    yield
    assert not os.path.exists(MARKER), "a file's code ran as it loaded"


def _same(a, b):
    assert type(a) is type(b)
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)
    elif isinstance(a, dict):
        assert sorted(a) == sorted(b)
        for k in a:
            _same(a[k], b[k])
    else:
        assert a == b


def test_demonstrations_round_trip_exactly(tmp_path):
    pairs = expert_demonstrations(3, "continuous", seed=1, max_episode_steps=7)
    pairs += expert_demonstrations(2, "binary", seed=2, max_episode_steps=5)
    pairs[1][0].step_times = np.arange(7, dtype=np.float64) * 0.1
    pairs[1][0].participant, pairs[1][0].episode_id = "004", 42
    pairs.append((pairs[0][0], None))  # no feedback
    key = {"dataset": "abc", "noise_tau": 0.2, "seed": 1}
    save_pairs(tmp_path / "d.pkl", pairs, key)
    got_key, got = load_pairs(tmp_path / "d.pkl")
    assert got_key == key and len(got) == len(pairs)
    for (e0, f0), (e1, f1) in zip(pairs, got):
        for name in ("obs", "achieved_goal", "desired_goal", "actions", "rewards", "successes", "episode_id", "source",
                     "participant", "labels"):
            _same(getattr(e0, name), getattr(e1, name))
        assert (e0.step_times is None) == (e1.step_times is None)
        if e0.step_times is not None:
            _same(e0.step_times, e1.step_times)
        assert (f0 is None) == (f1 is None)
        if f0 is not None:
            assert Granularity(f0.granularity) is f1.granularity
            for name in ("predicted_class", "confidence"):
                _same(np.asarray(getattr(f0, name)), getattr(f1, name))
            assert (f0.error_estimate is None) == (f1.error_estimate is None)


def test_a_pickle_cache_is_not_loaded(tmp_path):
    p = tmp_path / "demos.pkl"
    p.write_bytes(pickle.dumps({"key": {}, "demos": _Boom()}))
    with pytest.raises(PairsFileError, match=r"demos\.pkl: not a NeuroLoop demonstrations file .*pickles"):
        load_pairs(p)
    p.write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(PairsFileError, match=r"demos\.pkl: not a NeuroLoop demonstrations file"):
        load_pairs(p)


def test_a_checkpoint_that_would_run_code_is_refused_naming_the_file(tmp_path):
    p = tmp_path / "checkpoint.pt"
    torch.save({"agent": {}, "extra": _Boom()}, p)
    with pytest.raises(ValueError, match=r"checkpoint\.pt: not loaded: it holds posix\.system, which a checkpoint "
                                         r"may not"):
        Learner.read_checkpoint(p)


def test_a_checkpoint_with_arrays_rng_states_and_a_backlog_loads(tmp_path):
    pairs = expert_demonstrations(1, "binary", seed=0, max_episode_steps=4)
    ep, fb = pairs[0]
    state = {"x": np.float64(2.5), "n": np.int64(3), "a": np.arange(4, dtype=np.float32),
             "rng": np.random.default_rng(0).bit_generator.state, "backlog": [(ep, fb, True)],
             "fb": Feedback(Granularity.TERNARY, np.zeros(4, np.int64), np.ones(4, np.float32))}
    torch.save(state, tmp_path / "c.pt")
    got = Learner.read_checkpoint(tmp_path / "c.pt")
    assert got["x"] == 2.5 and got["n"] == 3 and got["a"].dtype == np.float32
    assert got["rng"] == state["rng"]
    np.testing.assert_array_equal(got["backlog"][0][0].obs, ep.obs)
    assert got["fb"].granularity is Granularity.TERNARY
    torch.save({"x": 1}, tmp_path / "other.pt")  # a torch file of someone else's: one sentence, not a KeyError later
    assert Learner.read_checkpoint(tmp_path / "other.pt") == {"x": 1}  # the safe loader reads any plain torch file
    with pytest.raises(ValueError, match=r"other\.pt: a torch file but not a NeuroLoop learner checkpoint"):
        Learner.read_learner_checkpoint(tmp_path / "other.pt")
    torch.save({"format": CHECKPOINT_FORMAT, "config": {}}, tmp_path / "ours.pt")
    assert Learner.read_learner_checkpoint(tmp_path / "ours.pt")["config"] == {}


def _rewrite(src, dst, replace):
    """Copy the .npz ``src`` to ``dst`` with the members named in ``replace`` (name -> .npy bytes)."""
    import zipfile

    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            zout.writestr(info.filename, replace.get(info.filename, zin.read(info.filename)))


def _npy(header: dict, body: bytes) -> bytes:
    import io

    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, header)
    return buf.getvalue() + body


def test_a_demonstrations_file_with_a_lying_header_is_refused_without_allocating(tmp_path):
    """Issue 39: an array header claiming shape (2**40, 25) ended the run with MemoryError (100 TiB),
    a JSON list as header.json with AttributeError; both are a PairsFileError naming the file."""
    good = tmp_path / "good.npz"
    save_pairs(good, expert_demonstrations(2, "binary", seed=1, max_episode_steps=5), {"k": 1})
    huge = tmp_path / "huge.npz"
    _rewrite(good, huge, {"obs.npy": _npy({"descr": "<f4", "fortran_order": False, "shape": (2**40, 25)}, b"\0" * 64)})
    with pytest.raises(PairsFileError, match=r"huge\.npz: damaged demonstrations file: array obs\.npy claims shape "
                                             r"\(1099511627776, 25\)"):
        load_pairs(huge)
    listed = tmp_path / "listed.npz"
    body = np.frombuffer(b'["not", "an", "object"]', np.uint8)
    _rewrite(good, listed, {"header.json.npy": _npy(np.lib.format.header_data_from_array_1_0(body), body.tobytes())})
    with pytest.raises(PairsFileError, match=r"listed\.npz: its header\.json holds a list"):
        load_pairs(listed)
    assert load_pairs(good)[0] == {"k": 1}
