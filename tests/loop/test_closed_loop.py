"""The closed loop in one process (loop/feedback.py): which episode gets which feedback, and a real
short run with the causal participant, a per-participant decoder and the learner."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from neuroloop_nodes.agent.config import FeedbackConfig
from neuroloop_nodes.loop.feedback import InProcessFeedback
from neuroloop_nodes.types import Episode


def _ep(eid, n=20):
    return Episode(obs=np.zeros((n + 1, 25), np.float32), achieved_goal=np.zeros((n + 1, 3), np.float32),
                   desired_goal=np.zeros(3, np.float32), actions=np.zeros((n, 4), np.float32),
                   rewards=-np.ones(n, np.float32), successes=np.zeros(n, bool), episode_id=eid, source="online")


class ScriptedParticipant:
    """Sends, on each episode, the windows the script names: (episode, step, true binary label)."""

    def __init__(self, script):
        self.script = list(script)

    def react(self, ep, first_index):
        spec = SimpleNamespace(window_seconds=4.0)
        return [SimpleNamespace(index=first_index + i, episode_id=e, step_index=s, labels={"binary": float(y), "continuous": float(y)},
                                features=np.full(3, float(y)), participant="001", condition="RW",
                                recording_time=100.0, spec=spec)
                for i, (e, s, y) in enumerate(self.script.pop(0))]


class SignDecoder:
    """Decodes class 1 where the first feature is positive, confidence 0.75."""

    def decode_batch(self, x):
        c = (x[:, 0] > 0).astype(np.int64)
        return c, np.full(len(c), 0.75), np.zeros((len(c), 2)), np.full(len(c), np.nan)


def test_an_episode_waits_for_the_windows_that_come_with_the_next_one():
    # episode 0: windows for steps 2 and 9 while it is shown; the one for step 18 comes with episode 1
    p = ScriptedParticipant([[(0, 2, 1), (0, 9, 1)], [(0, 18, 0), (1, 5, 1)], [(1, 15, 1)]])
    loop = InProcessFeedback(p, SignDecoder(), "binary", FeedbackConfig(mode="decoded", credit="response", spread_steps=3))
    assert loop.take(_ep(0)) == []  # held: its last seconds are not watched yet
    ((ep0, fb0),) = loop.take(_ep(1))
    assert ep0.episode_id == 0
    want = np.full(20, -1)
    want[0:6], want[6:13], want[15:20] = 1, 1, 0  # each window credits its step +- 3
    np.testing.assert_array_equal(fb0.predicted_class, want)
    np.testing.assert_allclose(fb0.confidence[want >= 0], 0.75)
    # the true labels ride along for the oracle control
    np.testing.assert_array_equal(ep0.labels["binary"], np.where(want >= 0, np.where(np.arange(20) >= 15, 0, 1), -1))
    ((ep1, fb1),) = loop.take(_ep(2))
    assert ep1.episode_id == 1 and (fb1.predicted_class[2:9] == 1).all() and (fb1.predicted_class[12:19] == 1).all()
    s = loop.summary()
    assert s["windows"] == 5 and s["feedback_missing"] == 0 and s["feedback_applied"] == 18 + 14


@pytest.fixture(scope="module")
def v3_decoder(small_v3_dataset, tmp_path_factory):
    from neuroloop_nodes.decoders.training import train_per_participant

    root, _ = small_v3_dataset
    out = tmp_path_factory.mktemp("v3_decoder") / "per_participant"
    return str(train_per_participant(root, "passive", "binary", "calibrated", out, member_decoder="lda"))


@pytest.mark.parametrize("arm", ["decoded", "constant"])
def test_a_short_closed_loop_run_applies_the_causal_participants_decoded_feedback(small_v3_dataset, v3_decoder,
                                                                                  tmp_path, arm):
    from neuroloop_nodes.loop.train_cli import main  # the front door: learn train --feedback MODE

    root, _ = small_v3_dataset
    out = tmp_path / arm
    rc = main(["train", "--feedback", arm, "--dataset", str(root), "--decoder", v3_decoder, "--participant", "001",
               "--out", str(out), "--no-progress",
               "--set", "total_steps=2600", "--set", "eval.every_steps=100000", "--set", "eval.n_episodes=2",
               "--set", "torch_threads=1", "--set", f"demos.dataset_dir={root}", "--set", "demos.task=passive",
               "--set", "demos.granularity=binary", "--set", "demos.decoder=lda", "--set", "demos.fitting=crossfit",
               "--set", "augmentation.condition=q_augmentation", "--set", "augmentation.online_centre=true",
               "--set", "schedule.every=4", "--set", "schedule.gradient_steps=2"])
    assert rc == 0
    s = json.loads((out / "closed_loop.json").read_text())
    assert s["status"] == "done" and s["online_feedback"] == arm and s["env_steps"] >= 2600
    assert s["windows"] > 10 and s["feedback_applied"] > 0 and s["feedback_missing"] == 0
    inj = json.loads((out / "injection.json").read_text())
    assert inj["labels"] == "decoded"  # the demonstrations keep their labels; only online feedback is the arm


def test_the_closed_loop_refuses_overlap_with_online_feedback(small_v3_dataset, v3_decoder, tmp_path, capsys):
    from neuroloop_nodes.loop.train_cli import main

    root, _ = small_v3_dataset
    rc = main(["train", "--feedback", "decoded", "--dataset", str(root), "--decoder", v3_decoder, "--out", str(tmp_path / "x"),
               "--set", "schedule.overlap=true"])
    assert rc == 2 and "schedule.overlap" in capsys.readouterr().err


class EpisodeCountDecoder:
    """A stream decoder (decoders/protocol.py StreamDecoder): the error it gives a window is how many
    windows of its episode it saw before it, /10; decode_batch must not be called."""

    name, granularity = "count", "continuous"

    def __init__(self):
        self.seen = {}

    def decode_batch(self, x):
        raise AssertionError("a stream decoder is fed through decode_stream")

    def decode(self, x):
        raise AssertionError("a stream decoder is fed through decode_stream")

    def decode_stream(self, x, participants, episodes):
        err = []
        for p, e in zip(participants, episodes):
            k = self.seen.get((p, e), 0)
            self.seen[(p, e)] = k + 1
            err.append(k / 10)
        n = len(err)
        return np.full(n, -1), np.full(n, 0.5), np.zeros((n, 0)), np.array(err)


def test_a_stream_decoder_gets_each_episodes_windows_in_order():
    """Issue 41: the in-process loop feeds a sequence decoder the windows of each episode in arrival order,
    with their participant and episode, as the decoder node does."""
    p = ScriptedParticipant([[(0, 2, 1), (0, 9, 1)], [(0, 18, 0), (1, 5, 1)], [(1, 15, 1)]])
    dec = EpisodeCountDecoder()
    loop = InProcessFeedback(p, dec, "continuous", FeedbackConfig(mode="decoded", credit="response", spread_steps=3))
    loop.take(_ep(0))
    ((ep0, fb0),) = loop.take(_ep(1))
    np.testing.assert_allclose(fb0.error_estimate[[2, 9, 18]], [0.0, 0.1, 0.2])  # 3rd window of episode 0 saw 2 before
    assert dec.seen == {("001", 0): 3, ("001", 1): 1}


def test_learn_train_names_what_the_closed_loop_takes(small_v3_dataset, v3_decoder, tmp_path, capsys):
    from neuroloop_nodes.loop.train_cli import main

    root, _ = small_v3_dataset
    # the participant's options without --feedback
    assert main(["train", "--out", str(tmp_path / "a"), "--dataset", str(root)]) == 2
    assert "--dataset: the participant's options go with --feedback MODE" in capsys.readouterr().err
    assert main(["train", "--feedback", "decodd", "--out", str(tmp_path / "b"), "--dataset", str(root),
                 "--decoder", v3_decoder]) == 2
    assert "parameter 'feedback.mode' must be one of" in capsys.readouterr().err
    assert main(["train", "--feedback", "decoded", "--resume", "--out", str(tmp_path / "c"), "--dataset", str(root),
                 "--decoder", v3_decoder]) == 2
    assert "--resume and --run-name are the trainer's" in capsys.readouterr().err

    assert main(["train", "--feedback", "decoded", "--out", str(tmp_path / "d"), "--dataset", str(root)]) == 2
    assert "feedback.mode decoded needs --decoder" in capsys.readouterr().err and not (tmp_path / "d").exists()
    assert main(["train", "--feedback", "decoded", "--out", str(tmp_path / "e"), "--dataset", str(root),
                 "--decoder", v3_decoder, "--set", "feedback.credit=sideways"]) == 2
    err = capsys.readouterr().err
    assert "feedback.credit" in err and "response" in err and not (tmp_path / "e").exists()
    # --set feedback.mode=off is the word off, not YAML's false: the trainer alone, so the participant's options are refused
    assert main(["train", "--set", "feedback.mode=off", "--out", str(tmp_path / "f"), "--dataset", str(root)]) == 2
    assert "go with --feedback MODE" in capsys.readouterr().err and not (tmp_path / "f").exists()


def test_the_closed_loop_options_are_the_config_fields(capsys):
    """Every scalar field of ClosedLoopConfig is an option of `learn train`, its help the field's own doc."""
    import dataclasses

    from neuroloop_nodes.configbase import field_docs
    from neuroloop_nodes.loop.feedback import ClosedLoopConfig
    from neuroloop_nodes.loop.train_cli import main

    with pytest.raises(SystemExit):
        main(["train", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    docs = field_docs(ClosedLoopConfig)
    for f in dataclasses.fields(ClosedLoopConfig):
        assert "--" + f.name.replace("_", "-") in text
        assert f"{' '.join(docs[f.name].split())} (default: {f.default})" in text
