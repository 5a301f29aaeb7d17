"""The README's and the guide's commands work as written (issue 39 item 4).

Every `./nl ...` line in their code blocks is checked against the tool it calls, as a real process
through ./nl (the way a reader from a fresh clone runs it): its subcommand exists and takes every
--flag the line gives; `./nl run PKG EXE` names an installed executable and `./nl launch PKG GRAPH` an
installed graph. The commands that need no long run are run for real.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
from pathlib import Path

import pytest

DOCS = ("README.md", "docs/guide.md")
TOOLS = {"decoders", "learn", "sweep", "lsl", "report", "bag", "doctor", "topic", "node"}


def documented_commands(repo: Path) -> list[tuple[str, str]]:
    """(source file, command) for every ./nl command in the docs' code blocks, placeholders kept."""
    out = []
    for doc in DOCS:
        in_block = False
        for line in (repo / doc).read_text().splitlines():
            if line.lstrip().startswith("```"):
                in_block = not in_block
                continue
            if not in_block:
                continue
            code = re.split(r"\s#\s", line, maxsplit=1)[0].rstrip().rstrip("\\").strip()
            for part in code.split(";"):
                part = re.sub(r"^(?:[A-Z_]+=\S+\s+)+", "", part.strip())  # NEUROLOOP_SOURCE=lsl ./nl up
                if part.startswith("./nl "):
                    out.append((doc, part))
    return out


def _words(cmd: str) -> list[str]:
    return shlex.split(cmd.replace("<", "").replace(">", ""))[1:]


def _nl(repo: Path, *args: str, timeout: int = 120) -> subprocess.CompletedProcess:
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    return subprocess.run([str(repo / "nl"), *args], capture_output=True, text=True, timeout=timeout, env=env,
                          cwd=repo)


def test_the_docs_hold_the_commands_a_reader_runs(repo_root):
    cmds = {c for _, c in documented_commands(repo_root)}
    assert {"./nl up", "./nl test", "./nl learn config"} <= cmds, sorted(cmds)[:20]
    assert len(cmds) > 30


def _by_tool(repo: Path) -> dict[tuple[str, ...], set[str]]:
    """{(tool, subcommand): the --flags the docs give it}."""
    groups: dict[tuple[str, ...], set[str]] = {}
    for _, cmd in documented_commands(repo):
        w = _words(cmd)
        if not w or w[0] not in TOOLS:
            continue
        if w[0] in ("report", "doctor"):
            key = (w[0],)
        else:
            key = (w[0], w[1]) if len(w) > 1 and not w[1].startswith("-") else (w[0],)
        flags = {a.split("=")[0] for a in w[len(key):] if a.startswith("--")}
        groups.setdefault(key, set()).update(flags)
    return groups


def test_every_documented_subcommand_takes_the_flags_the_docs_give(repo_root):
    groups = _by_tool(repo_root)
    assert ("decoders", "train") in groups and ("learn", "train") in groups and ("sweep", "run") in groups
    wrong = []
    for key, flags in sorted(groups.items()):
        r = _nl(repo_root, *key, "--help")
        if r.returncode != 0:
            wrong.append(f"./nl {' '.join(key)} --help exits {r.returncode}: {r.stderr.strip()[-300:]}")
            continue
        missing = sorted(f for f in flags if not re.search(rf"(?<![\w-]){re.escape(f)}(?![\w-])", r.stdout))
        if missing:
            wrong.append(f"./nl {' '.join(key)} takes no {missing}")
    assert not wrong, "\n".join(wrong)


def test_documented_executables_and_graphs_are_installed(repo_root):
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    wrong = []
    for doc, cmd in documented_commands(repo_root):
        w = _words(cmd)
        if len(w) >= 3 and w[0] == "run":
            exe = Path(get_package_prefix(w[1])) / "lib" / w[1] / w[2]
            if not os.access(exe, os.X_OK):
                wrong.append(f"{doc}: {cmd}: no executable {exe}")
        if len(w) >= 3 and w[0] == "launch":
            share = Path(get_package_share_directory(w[1])) / "launch"
            if not any((share / f"{w[2]}{ext}").is_file() for ext in (".graph.yaml", ".launch.py", "")):
                wrong.append(f"{doc}: {cmd}: no graph {w[2]} in {share}")
    assert not wrong, "\n".join(wrong)


@pytest.mark.parametrize("cmd", [("help",), ("learn", "config"), ("sweep", "presets"),
                                 ("sweep", "expand", "--preset", "small")])
def test_the_short_documented_commands_run(repo_root, cmd):
    r = _nl(repo_root, *cmd)
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr[-800:]
    assert r.stdout.strip()


def test_the_guides_loopback_wrapper_runs_from_a_fresh_shell(repo_root):
    """The guide's `PYTHONPATH=neuroloop_nodes .venv/bin/python -m neuroloop_nodes.loopback private -- CMD`,
    with nothing sourced: it finds its module and runs CMD (or says in a line why it cannot here)."""
    line = next(x for x in (repo_root / "docs" / "guide.md").read_text().splitlines()
                if "neuroloop_nodes.loopback private" in x)
    assert "PYTHONPATH=neuroloop_nodes .venv/bin/python -m neuroloop_nodes.loopback private --" in line
    env = {k: v for k, v in os.environ.items() if not k.startswith(("AMENT", "COLCON", "PYTHONPATH"))}
    env["PYTHONPATH"] = "neuroloop_nodes"
    r = subprocess.run([str(repo_root / ".venv" / "bin" / "python"), "-m", "neuroloop_nodes.loopback", "private",
                        "--", "true"], capture_output=True, text=True, timeout=60, env=env, cwd=repo_root)
    assert "No module named" not in r.stderr and "Traceback" not in r.stderr, r.stderr[-500:]
    assert r.returncode == 0 or r.stderr.strip(), (r.returncode, r.stderr)
