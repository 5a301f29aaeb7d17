"""Every user-facing entry point under bad and hostile input, as a real process (issue 39).

One table: the command (a module run as ``python -m``, as ``./nl`` and the console scripts do), the case,
and what the user must see. Each case must exit 2 (bad input), print no traceback, name the file or
parameter in its last lines, never advise turning a safety check off, run nothing a file names and
leave no output behind. The nodes under hostile parameters are tested as ROS processes in tests/ros.
"""

from __future__ import annotations

import os
import pickle
import re
import subprocess
import sys
from pathlib import Path

import pytest

MARKER = "PWNED"  # what a payload that ran would have created


class _Payload:
    """Unpickling this calls os.system(touch MARKER): a file that runs code as it loads."""

    def __init__(self, path: Path):
        self.path = path

    def __reduce__(self):
        return (os.system, (f"touch {self.path}",))


def _files(d: Path) -> dict[str, Path]:
    """The hostile and wrong files of the table, made once."""
    f = {}
    laughs = ['a: &a ["x","x","x","x","x","x","x","x","x"]']
    for i, k in enumerate("bcdefghi"):
        prev = "abcdefghi"[i]
        laughs.append(f"{k}: &{k} [{','.join([f'*{prev}'] * 9)}]")
    f["bomb.yaml"] = d / "bomb.yaml"
    f["bomb.yaml"].write_text("\n".join(laughs) + "\n")  # "billion laughs": aliases, read by reference
    f["evil.yaml"] = d / "evil.yaml"
    f["evil.yaml"].write_text(f'!!python/object/apply:os.system ["touch {d / MARKER}"]\n')
    f["list.yaml"] = d / "list.yaml"
    f["list.yaml"].write_text("- a\n- b\n")
    f["garbage.bin"] = d / "garbage.bin"
    f["garbage.bin"].write_text("just text\n")
    f["emptydir"] = d / "emptydir"
    f["emptydir"].mkdir()
    f["evil.pt"] = d / "evil.pt"
    f["evil.pt"].write_bytes(pickle.dumps({"format": "neuroloop-learner-v1", "config": _Payload(d / MARKER)}))
    import torch

    torch.save({"weights": torch.zeros(64)}, d / "other.pt")
    f["other.pt"] = d / "other.pt"
    whole = (d / "other.pt").read_bytes()
    f["truncated.pt"] = d / "truncated.pt"
    f["truncated.pt"].write_bytes(whole[: len(whole) // 2])
    f["bad.json"] = d / "art.json"
    f["bad.json"].write_text('{"kind": ')
    (d / "art.skops").write_bytes(b"garbage")
    f["huge.xdf"] = d / "huge.xdf"  # a header chunk that claims 2**62 bytes
    f["huge.xdf"].write_bytes(b"XDF:" + bytes([8]) + (2**62).to_bytes(8, "little") + b"\x01\x00<info/>")
    f["run_bad_csv"] = d / "run_bad_csv"
    f["run_bad_csv"].mkdir()
    (f["run_bad_csv"] / "eval.csv").write_bytes(b"\xff\xfe\x00garbage\x00\n\x01")
    f["fake.snirf"] = d / "x.snirf"
    f["fake.snirf"].write_bytes(b"not hdf5 at all")
    f["csv"] = d / "001_RW_processed.csv"
    f["csv"].write_text("a,b\n1,2\n")
    return f


# (id, module, argv with {file} placeholders, text the error must name)
CASES = [
    ("decoders-info-missing", "decoders.decoder_cli", ["info", "{d}/missing"], "missing"),
    ("decoders-info-file", "decoders.decoder_cli", ["info", "{garbage.bin}"], "garbage.bin"),
    ("decoders-inspect-missing", "decoders.decoder_cli", ["inspect", "{d}/missing"], "missing.json"),
    ("decoders-inspect-truncated-json", "decoders.decoder_cli", ["inspect", "{d}/art"], "art.json"),
    ("decoders-evaluate-empty", "decoders.decoder_cli", ["evaluate", "{emptydir}"], "emptydir"),
    ("decoders-train-empty", "decoders.decoder_cli", ["train", "{emptydir}", "--out", "{d}/out_decoder"], "emptydir"),
    ("decoders-calibrate-missing", "sources.calibration", ["--out", "{d}/out_cal", "{d}/missing"], "missing"),
    ("learn-config-bomb", "loop.train_cli", ["config", "--config", "{bomb.yaml}"], "bomb.yaml"),
    ("learn-config-tag", "loop.train_cli", ["config", "--config", "{evil.yaml}"], "evil.yaml"),
    ("learn-config-list", "loop.train_cli", ["config", "--config", "{list.yaml}"], "list.yaml"),
    ("learn-config-missing", "loop.train_cli", ["config", "--config", "{d}/missing.yaml"], "missing.yaml"),
    ("learn-config-range", "loop.train_cli", ["config", "--set", "schedule.every=-1"], "schedule.every"),
    ("learn-config-unknown", "loop.train_cli", ["config", "--set", "nosuch.key=1"], "nosuch.key"),
    ("learn-evaluate-text", "loop.train_cli", ["evaluate", "{garbage.bin}"], "garbage.bin"),
    ("learn-evaluate-truncated", "loop.train_cli", ["evaluate", "{truncated.pt}"], "truncated.pt"),
    ("learn-evaluate-other-torch", "loop.train_cli", ["evaluate", "{other.pt}"], "other.pt"),
    ("learn-evaluate-payload", "loop.train_cli", ["evaluate", "{evil.pt}"], "evil.pt"),
    ("learn-evaluate-missing", "loop.train_cli", ["evaluate", "{d}/missing.pt"], "missing.pt"),
    ("learn-train-payload-resume", "loop.train_cli",
     ["train", "--out", "{d}/out_run", "--resume", "--set", "total_steps=100"], "out_run"),
    ("sweep-run-bomb", "experiments.sweep_cli", ["run", "--sweep", "{bomb.yaml}", "--out", "{d}/out_sweep"], "bomb.yaml"),
    ("sweep-run-tag", "experiments.sweep_cli", ["run", "--sweep", "{evil.yaml}", "--out", "{d}/out_sweep"], "evil.yaml"),
    ("sweep-run-missing", "experiments.sweep_cli", ["run", "--sweep", "{d}/missing.yaml"], "missing.yaml"),
    ("sweep-run-preset", "experiments.sweep_cli", ["run", "--preset", "nosuch", "--out", "{d}/out_sweep"], "nosuch"),
    ("sweep-report-missing", "experiments.sweep_cli", ["report", "{d}/missing"], "missing"),
    ("sweep-status-empty", "experiments.sweep_cli", ["status", "{emptydir}"], "emptydir"),
    ("prepare-bomb", "tools.prepare", ["--params", "{bomb.yaml}", "--out", "{d}/out_prep/p.yaml"], "bomb.yaml"),
    ("prepare-tag", "tools.prepare", ["--params", "{evil.yaml}", "--out", "{d}/out_prep/p.yaml"], "evil.yaml"),
    ("prepare-list", "tools.prepare", ["--params", "{list.yaml}", "--out", "{d}/out_prep/p.yaml"], "list.yaml"),
    ("prepare-missing", "tools.prepare", ["--params", "{d}/missing.yaml", "--out", "{d}/out_prep/p.yaml"],
     "missing.yaml"),
    ("report-missing", "report.page", ["{d}/missing"], "missing"),
    ("report-empty", "report.page", ["{emptydir}"], "emptydir"),
    ("report-bad-csv", "report.page", ["{run_bad_csv}", "--no-video"], "eval.csv"),
    ("bag-info-missing", "tools.nl_cli", ["bag", "info", "{d}/missing"], "missing"),
    ("bag-info-text", "tools.nl_cli", ["bag", "info", "{garbage.bin}"], "garbage.bin"),
    ("bag-info-empty", "tools.nl_cli", ["bag", "info", "{emptydir}"], "emptydir"),
    ("lsl-play-csv", "sources.lsl", ["play", "{csv}", "--wait-for-consumer-s", "0"], "001_RW_processed.csv"),
    ("lsl-play-snirf-garbage", "sources.lsl", ["play", "{fake.snirf}", "--wait-for-consumer-s", "0"], "x.snirf"),
    ("lsl-play-huge-xdf", "sources.lsl", ["play", "{huge.xdf}", "--wait-for-consumer-s", "0"], "huge.xdf"),
    ("lsl-play-missing", "sources.lsl", ["play", "{d}/missing", "--wait-for-consumer-s", "0"], "missing"),
]
NOT_SOURCED = [  # the ROS commands of the console script `neuroloop` run outside a sourced workspace
    ("run-not-sourced", "tools.nl_cli", ["run", "neuroloop_nodes", "learner"], "AMENT_PREFIX_PATH"),
    ("launch-not-sourced", "tools.nl_cli", ["launch", "neuroloop_nodes", "loop"], "AMENT_PREFIX_PATH"),
    ("bag-play-not-sourced", "tools.nl_cli", ["bag", "play", "{garbage.bin}"], "AMENT_PREFIX_PATH"),
]


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile")
    files = _files(d)
    (d / "out_run").mkdir()  # a run directory whose checkpoint is the payload: --resume must refuse it
    (d / "out_run" / "checkpoint.pt").write_bytes(files["evil.pt"].read_bytes())
    return d, files


def _run(module: str, argv: list[str], d: Path, files: dict[str, Path], repo: Path, sourced: bool = True):
    names = {"d": d, **files}
    args = [re.sub(r"\{([^}]+)\}", lambda m: str(names[m.group(1)]), a) for a in argv]
    env = {**os.environ, "PYTHONPATH": str(repo / "neuroloop_nodes"), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    if not sourced:
        env.pop("AMENT_PREFIX_PATH", None)
    return subprocess.run([sys.executable, "-m", f"neuroloop_nodes.{module}", *args], capture_output=True, text=True,
                          timeout=180, env=env, cwd=d)


def _check(r: subprocess.CompletedProcess, name: str, d: Path) -> None:
    out = r.stdout + r.stderr
    tail = "\n".join(r.stderr.strip().splitlines()[-3:])
    assert "Traceback" not in out, out[-2000:]
    assert r.returncode == 2, (r.returncode, out[-1500:])
    assert name in tail, f"the error's last lines do not name {name!r}:\n{tail}"
    assert "weights_only=False" not in out and "--trust-pickle" not in tail
    assert not (d / MARKER).exists(), "a file ran code as it was read"
    for out_dir in ("out_decoder", "out_cal", "out_sweep", "out_prep"):
        assert not (d / out_dir).exists(), f"{out_dir} was left behind"
    assert not (d / "emptydir" / "report.html").exists() and not (d / "run_bad_csv" / "report.html").exists()


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_clear_line_and_exit_2(case, table, repo_root):
    _, module, argv, name = case
    d, files = table
    _check(_run(module, argv, d, files, repo_root), name, d)


@pytest.mark.parametrize("case", NOT_SOURCED, ids=[c[0] for c in NOT_SOURCED])
def test_ros_commands_outside_a_sourced_workspace_say_how_to_source_it(case, table, repo_root):
    _, module, argv, name = case
    d, files = table
    r = _run(module, argv, d, files, repo_root, sourced=False)
    _check(r, name, d)
    assert "source ros2_ws/install/setup.bash" in r.stderr


def test_ctrl_c_during_lsl_play_is_one_line_and_exit_130(small_dataset, netns, repo_root, tmp_path):
    """`./nl lsl play DATASET` stopped by a terminal's Ctrl-C (SIGINT to the process group), in a network
    namespace of its own (the outlet binds every interface there is: only loopback here)."""
    import signal
    import time

    env = {**os.environ, "PYTHONPATH": str(repo_root / "neuroloop_nodes"), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
           "PYTHONUNBUFFERED": "1"}
    env.pop("LSLAPICFG", None)
    log = tmp_path / "play.log"
    cmd = netns + ["sh", "-c", 'ip link set lo up && exec "$0" -m neuroloop_nodes.sources.lsl play "$1" --rate-factor 1 --wait-for-consumer-s 0',
                   sys.executable, str(small_dataset[0])]
    with log.open("wb") as fh:
        p = subprocess.Popen(cmd, env=env, stdout=fh, stderr=subprocess.STDOUT, cwd=tmp_path, start_new_session=True)
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and "stream" not in log.read_text(errors="replace") and p.poll() is None:
            time.sleep(0.5)
        time.sleep(1.0)
        os.killpg(p.pid, signal.SIGINT)
        rc = p.wait(30)
    out = log.read_text(errors="replace")
    assert rc == 130, (rc, out[-2000:])
    assert "Traceback" not in out and "KeyboardInterrupt" not in out, out[-2000:]


def test_bag_plays_options_are_the_players_parameters_and_checked_before_it_starts(capsys):
    """./nl bag play's options are generated from BagPlayerConfig: a bad value is refused by the config's
    check, naming the parameter, before any ROS process starts (no sourced workspace needed)."""
    from neuroloop_nodes.tools.nl_cli import main

    assert main(["bag", "play", "bags/sample_loop", "--rate", "-1"]) == 2
    assert "parameter 'rate' must be in [0, inf], got -1.0" in capsys.readouterr().err
    assert main(["bag", "play", "bags/sample_loop", "--remap", "/a=/b"]) == 2
    assert "parameter 'remap': remap '/a=/b' must look like /from:=/to" in capsys.readouterr().err
