"""The causal response (data/causal.py), generator v3 and the causal simulated participant: what a
window shows depends on the steps before it and never on a step after it."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from neuroloop_nodes.configbase import ConfigError
from neuroloop_nodes.data.causal import (BurstClock, CausalSignal, DriveModel, Physiology, hrf, step_drive,
                                         step_events)
from neuroloop_nodes.data.features import make_windows


def _windows(drive: np.ndarray, times: np.ndarray):
    """The windows of one modelled session with every random stream fixed (only the drive varies)."""
    sig = CausalSignal(Physiology.draw(np.random.default_rng(1)), np.random.default_rng(2), 1.8, 1.0)
    st = BurstClock(0.0, np.random.default_rng(3)).until(times[-1] + 8.0)
    sig.see(times, drive, horizon=st[-1])
    return make_windows(st, sig.render(st), stride=1)


def test_a_window_changes_with_a_past_step_and_never_with_a_future_one():
    times = 6.0 + 0.106 * np.arange(400)
    drive = np.random.default_rng(0).uniform(0, 1, 400)
    base = _windows(drive, times)
    k = 200
    changed = drive.copy()
    changed[k] += 8.0  # e.g. a drop seen at step k
    after = _windows(changed, times)
    np.testing.assert_array_equal(base.end_time, after.end_time)
    before_k = base.end_time < times[k]
    assert before_k.sum() > 20
    np.testing.assert_array_equal(base.features[before_k], after.features[before_k])  # the future: no trace
    np.testing.assert_array_equal(base.samples[before_k], after.samples[before_k])
    # the past: the response peaks about 5 s after the step, and the windows then differ
    peak = (base.end_time > times[k] + 4.0) & (base.end_time < times[k] + 7.0)
    assert peak.any() and np.all(np.abs(base.features[peak] - after.features[peak]).max(axis=1) > 0)


def test_the_hrf_is_zero_before_the_step_and_peaks_after_the_delay():
    tau = np.linspace(-5, 40, 4501)
    h = hrf(tau, 5.0)
    assert np.all(h[tau < 0] == 0) and np.all(h[tau >= 30] == 0)
    assert 4.0 < tau[np.argmax(h)] < 6.0
    assert np.trapezoid(h, tau) == pytest.approx(1.0, abs=0.02)


def test_render_refuses_samples_past_the_steps_seen():
    sig = CausalSignal(Physiology(), np.random.default_rng(0))
    sig.see(np.array([1.0, 1.1]), np.array([1.0, 1.0]), horizon=2.0)
    sig.render(np.array([1.5, 2.0]))
    with pytest.raises(ValueError, match="steps are seen only up to 2.000 s"):
        sig.render(np.array([2.5]))
    with pytest.raises(ValueError, match="before the rendered horizon"):
        sig.see(np.array([1.9]), np.array([1.0]))


def _obs(T=6):
    """Hand-made Fetch observations: grip at the object from step 1, closed on it; lifted at step 2;
    released aloft at step 4."""
    o = np.zeros((T + 1, 25))
    o[:, 3:6] = [1.3, 0.7, 0.42]  # the object on the table
    o[:, 0:3] = [1.5, 0.7, 0.6]  # the gripper away from it
    o[:, 9:11] = 0.05  # fingers open
    for t in (2, 3, 4):  # t = obs index: after steps 1, 2, 3
        o[t, 0:3] = o[t, 3:6] = [1.3, 0.7, 0.42 + (0.0 if t == 2 else 0.05)]
        o[t, 9:11] = 0.025
    o[5, 3:6] = [1.3, 0.7, 0.44]  # step 4 lets go aloft: falling, fingers open again
    o[5, 0:3] = [1.3, 0.7, 0.50]
    return o


def test_events_are_detected_from_what_was_seen_up_to_each_step():
    ev = ev0 = step_events(_obs(), np.zeros(6, bool))
    assert np.flatnonzero(ev["grasp"]).tolist() == [1]
    assert np.flatnonzero(ev["lift"]).tolist() == [2]
    assert np.flatnonzero(ev["drop"]).tolist() == [4]
    assert np.flatnonzero(ev["failure"]).tolist() == [5] and not ev["success"].any()
    assert not step_events(_obs(), np.zeros(6, bool), final=False)["failure"].any()
    succ = np.array([0, 0, 0, 1, 1, 1], bool)
    ev = step_events(_obs(), succ)
    assert np.flatnonzero(ev["success"]).tolist() == [3] and not ev["failure"].any()
    # an event at step k does not depend on the steps after it
    later = _obs()
    later[6:, 3:6] = [0.0, 0.0, 0.0]
    for name in ("grasp", "lift", "drop"):
        np.testing.assert_array_equal(step_events(later, np.zeros(6, bool))[name][:5], ev0[name][:5])


def test_the_drive_adds_the_capped_error_and_the_event_weights():
    m = DriveModel(error_weight=1.0, error_scale=2.0, event_weights={"drop": 8.0, "success": -8.0})
    ev = {e: np.zeros(3, bool) for e in ("grasp", "lift", "drop", "success", "failure")}
    ev["drop"][1] = ev["success"][2] = True
    np.testing.assert_allclose(step_drive(np.array([1.0, 5.0, 0.0]), ev, m), [0.5, 9.0, -8.0])
    with pytest.raises(ConfigError, match="unknown events"):
        DriveModel(event_weights={"sneeze": 1.0}).validate()


@pytest.fixture()
def v3_dataset(small_v3_dataset):
    return small_v3_dataset


def test_generator_v3_keeps_v2s_robot_episodes_and_writes_the_participants_physiology(v3_dataset, small_dataset):
    from neuroloop_nodes.data.loader import SYNTHETIC_MARKER
    from neuroloop_nodes.data.taskdata import read_taskdata

    root, meta = v3_dataset
    marker = json.loads((root / SYNTHETIC_MARKER).read_text())
    assert marker["generator"] == 3 and marker["config"]["response"] == "causal"
    assert set(marker["physiology"]) == {"001_RW", "002_RW", "003_RW", "004_RP", "005_RP", "006_RP"}
    assert all(v > 0 for v in marker["response_scale"].values())
    Physiology.from_dict(marker["physiology"]["001_RW"])
    v2 = small_dataset[0]  # the same seed and policy, the label-locked response: the same robot episodes
    for f in sorted((root / "TaskData").glob("*.pickle")):
        a, b = read_taskdata(f), read_taskdata(v2 / "TaskData" / f.name)
        assert len(a.episodes) == len(b.episodes)
        assert all(np.array_equal(x.actions, y.actions) for x, y in zip(a.episodes, b.episodes))
    fa = (root / "fNIRS" / "FilteredData" / "001_RW_processed.csv").read_text()
    fb = (v2 / "fNIRS" / "FilteredData" / "001_RW_processed.csv").read_text()
    assert fa != fb  # but another response


def _online(demos, i, eid):
    return dataclasses.replace(demos[i], source="online", episode_id=eid)


def test_the_causal_participant_reacts_to_what_it_has_seen_only(v3_dataset):
    from neuroloop_nodes.data.demonstrations import load_demonstrations
    from neuroloop_nodes.data.loader import SYNTHETIC_MARKER
    from neuroloop_nodes.sources.participant import CausalParticipant

    root, _ = v3_dataset
    marker = json.loads((root / SYNTHETIC_MARKER).read_text())
    demos = load_demonstrations(root, "passive")

    def run(episodes):
        p = CausalParticipant(marker, demos, "001", stride_steps=10, seed=5)
        out, n = [], 0
        for ep in episodes:
            ws = p.react(ep, n)
            n += len(ws)
            out.append(ws)
        return out

    eps = [_online(demos, i, 100 + i) for i in range(3)]
    a = run(eps)
    assert sum(len(w) for w in a) > 10
    for batch in a:
        for w in batch:
            assert w.kind == "participant" and w.participant == "001" and w.synthetic and w.labels_known
            assert w.features.shape == (w.spec.n_features,) and np.all(np.isfinite(w.features))
    # a window names a step seen about `delay` before its end, never one after it
    eids = [w.episode_id for batch in a for w in batch]
    assert eids == sorted(eids) and set(eids) <= {100, 101, 102}
    # another third episode: everything sent before it is the same, bit for bit
    other = eps[:2] + [_online(demos, 5, 102)]
    b = run(other)
    for x, y in zip(a[:2], b[:2]):
        assert len(x) == len(y)
        for u, v in zip(x, y):
            np.testing.assert_array_equal(u.features, v.features)
    # another first episode changes what comes after it
    c = run([_online(demos, 5, 100)] + eps[1:])
    flat_a = np.concatenate([w.features[None] for batch in a[1:] for w in batch])
    flat_c = np.concatenate([w.features[None] for batch in c[1:] for w in batch])
    assert flat_a.shape == flat_c.shape and not np.array_equal(flat_a, flat_c)


def test_the_causal_participant_names_what_is_missing(v3_dataset, small_dataset):
    from neuroloop_nodes.data.demonstrations import load_demonstrations
    from neuroloop_nodes.data.loader import SYNTHETIC_MARKER
    from neuroloop_nodes.sources.participant import CausalParticipant

    root, _ = v3_dataset
    marker = json.loads((root / SYNTHETIC_MARKER).read_text())
    demos = load_demonstrations(root, "passive")
    with pytest.raises(ConfigError, match="no participant '009_RW'"):
        CausalParticipant(marker, demos, "9")
    v2_marker = json.loads((small_dataset[0] / SYNTHETIC_MARKER).read_text())
    with pytest.raises(ConfigError, match="not of generator v3"):
        CausalParticipant(v2_marker, demos, "001")


def test_the_participants_drive_can_be_the_action_error_or_the_events_alone(v3_dataset):
    """Issue 36 item 5: whether decoded feedback helps through action quality or through events needs
    a participant whose brain reacts to one of them alone."""
    from neuroloop_nodes.data.demonstrations import load_demonstrations
    from neuroloop_nodes.data.loader import SYNTHETIC_MARKER
    from neuroloop_nodes.loop.feedback import ClosedLoopConfig
    from neuroloop_nodes.sources.participant import CausalParticipant

    root, _ = v3_dataset
    marker = json.loads((root / SYNTHETIC_MARKER).read_text())
    demos = load_demonstrations(root, "passive")
    both, action, events = (CausalParticipant(marker, demos, "001", drive=d) for d in ("both", "action", "events"))
    assert both.model.error_weight > 0 and any(both.model.event_weights.values())
    assert action.model.error_weight == both.model.error_weight and not any(action.model.event_weights.values())
    assert events.model.error_weight == 0 and events.model.event_weights == both.model.event_weights
    ep = _online(demos, 0, 100)
    feats = {d: np.stack([w.features for w in p.react(ep, 0)]) for d, p in
             (("both", both), ("action", action), ("events", events))}
    assert not np.array_equal(feats["both"], feats["action"]) and not np.array_equal(feats["both"], feats["events"])
    with pytest.raises(ConfigError, match="participant_drive"):
        CausalParticipant(marker, demos, "001", drive="dreams")
    with pytest.raises(ConfigError, match="closed_loop.participant_drive"):
        ClosedLoopConfig(participant_drive="dreams")
