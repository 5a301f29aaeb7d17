"""The core's layers and the absence of import cycles (.importlinter), checked with import-linter."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_the_import_linter_contracts_hold():
    lint = Path(sys.executable).with_name("lint-imports")
    env = dict(os.environ, PYTHONPATH=str(REPO / "neuroloop_nodes"))
    p = subprocess.run([str(lint), "--config", str(REPO / ".importlinter"), "--no-cache"], cwd=REPO, env=env,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout[-4000:] + p.stderr[-2000:]
    assert "2 kept, 0 broken" in p.stdout


def test_a_layer_violation_is_caught(tmp_path):
    """The contract can fail: a data module that imports the agent breaks it."""
    import shutil

    pkg = tmp_path / "neuroloop_nodes"
    shutil.copytree(REPO / "neuroloop_nodes" / "neuroloop_nodes", pkg, ignore=shutil.ignore_patterns("__pycache__"))
    (pkg / "data" / "upward.py").write_text("from neuroloop_nodes.agent import config  # noqa\n")
    lint = Path(sys.executable).with_name("lint-imports")
    p = subprocess.run([str(lint), "--config", str(REPO / ".importlinter"), "--no-cache"], cwd=tmp_path,
                       env=dict(os.environ, PYTHONPATH=str(tmp_path)), capture_output=True, text=True, timeout=300)
    assert p.returncode != 0 and "neuroloop_nodes.data.upward -> neuroloop_nodes.agent" in p.stdout


def unexplained_function_imports(src: str) -> list[int]:
    """Lines of imports inside a function with no reason given: a comment on the import (or on
    another import of its consecutive block), or on the line above the block."""
    import ast
    import re

    lines = src.splitlines()
    out = []
    for fn in ast.walk(ast.parse(src)):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        for n in ast.walk(fn):
            if not isinstance(n, (ast.Import, ast.ImportFrom)):
                continue
            first, last = n.lineno - 1, n.end_lineno - 1
            while first > 0 and re.match(r"\s*(from|import) ", lines[first - 1]):
                first -= 1
            while last + 1 < len(lines) and re.match(r"\s*(from \S+ )?import |\s+\S.*\)$", lines[last + 1]):
                last += 1
            block = lines[first:last + 1]
            if not any("#" in line for line in block) and not (first > 0 and lines[first - 1].strip().startswith("#")):
                out.append(n.lineno)
    return sorted(set(out))


def test_every_import_inside_a_function_says_why():
    """An import inside a function is there only for an optional or heavy dependency, and says so
    in a line; anything else belongs at the top of its module."""
    missing = []
    for path in sorted((REPO / "neuroloop_nodes" / "neuroloop_nodes").rglob("*.py")):
        missing += [f"{path.relative_to(REPO)}:{n}" for n in unexplained_function_imports(path.read_text())]
    assert not missing, "imports inside functions without a reason (move them to the top or say why):\n" + "\n".join(missing)


def test_an_unexplained_function_import_is_caught():
    src = ("import os\n\n\ndef f():\n    # numpy only here\n    import numpy as np\n    return np\n\n\n"
           "def g():\n    import json\n    return json\n")
    assert unexplained_function_imports(src) == [11]


MODULE_LINES, NODE_LINES = 500, 200  # issue 38: a module a reader can hold; a node that is only a thin shell


def test_modules_and_nodes_stay_within_their_sizes():
    """Every module of the package at most 500 lines and every ROS node (nodes/*_node.py) at most
    200: a file that grows past them is split by what its parts do, not left to grow."""
    pkg = REPO / "neuroloop_nodes" / "neuroloop_nodes"
    over = []
    for path in sorted(pkg.rglob("*.py")):
        n = len(path.read_text().splitlines())
        limit = NODE_LINES if path.parent.name == "nodes" and path.name.endswith("_node.py") else MODULE_LINES
        if n > limit:
            over.append(f"{path.relative_to(REPO)}: {n} lines (at most {limit})")
    assert not over, "split these by what their parts do:\n" + "\n".join(over)
