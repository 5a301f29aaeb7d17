"""A disk that fills up mid-run: the trainer stops with the file it could not write named, the last
complete checkpoint and results.csv stay whole (no half-written row, no temporary file left), and a
resume once space is back continues exactly as an uninterrupted run. On a small tmpfs of its own."""

import errno

import pandas as pd
import pytest

from neuroloop_nodes.agent.learner import Learner
from neuroloop_nodes.loop.trainer import Trainer
from neuroloop_nodes.fileio import WriteError
from neuroloop_nodes.loop.session import Callback


@pytest.fixture()
def small_disk(tmpfs):
    return tmpfs("24m")


class FillAfterFirstCheckpoint(Callback):
    def __init__(self, filler):
        self.filler, self.done = filler, False

    def on_checkpoint(self, session, path):
        if self.done:
            return
        self.done = True
        with open(self.filler, "wb") as fh:  # take every free byte
            try:
                while True:
                    fh.write(b"\0" * (1 << 16))
                    fh.flush()
            except OSError as exc:
                assert exc.errno == errno.ENOSPC


def _rows(rows):
    return [{k: v for k, v in r.items() if k not in ("wall_s", "run")} for r in rows]


def test_full_disk_keeps_the_last_checkpoint_and_results_and_resumes_exactly(tiny_cfg, tmp_path, small_disk):
    cfg = tiny_cfg.with_overrides({"total_steps": 1500, "checkpoint_every_steps": 300, "eval.every_steps": 300})
    ref = Trainer(cfg, tmp_path / "ref", progress=False, tensorboard=False)
    assert ref.run() == "done"

    run = small_disk / "run"
    tr = Trainer(cfg, run, progress=False, tensorboard=False)
    tr.session.callbacks.append(FillAfterFirstCheckpoint(small_disk / "filler"))
    with pytest.raises(WriteError, match=r"writing .*(results\.csv|checkpoint\.pt): the disk is full; the previous "
                                         r"\S+ is unchanged") as err:
        tr.run()
    assert err.value.errno == errno.ENOSPC
    assert not [p.name for p in run.iterdir() if p.name.endswith(".tmp")]
    ckpt = Learner.read_checkpoint(run / "checkpoint.pt")  # whole, and the one written before the disk filled
    assert ckpt["counters"]["env_steps"] == 300
    on_disk = pd.read_csv(run / "results.csv")
    assert len(on_disk) >= 2 and on_disk.notna()[["env_steps", "success_rate", "mean_return"]].all().all()
    assert list(on_disk["env_steps"]) == [r["env_steps"] for r in ref.rows[: len(on_disk)]]

    (small_disk / "filler").unlink()
    again = Trainer(cfg, run, progress=False, tensorboard=False)
    again.resume()
    assert again.run() == "done"
    assert _rows(again.rows) == _rows(ref.rows)
