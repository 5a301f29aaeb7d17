"""The NeuroLoop graph description, read by both launchers.

`launch/<name>.graph.yaml` lists the nodes once. On a full ROS 2 install
`ros2 launch neuroloop_nodes loop.launch.py` turns it into launch_ros Nodes;
here `./nl launch neuroloop_nodes loop` starts the same processes itself.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml


class GraphError(ValueError):
    pass


@dataclass
class NodeSpec:
    package: str
    executable: str
    name: str
    params_file: str | None = None
    parameters: dict = field(default_factory=dict)
    remappings: dict = field(default_factory=dict)
    required: bool = False  # if it exits, the whole graph stops
    delay_s: float = 0.0
    namespace: str = ""  # e.g. /sim_1: a second instance of a node, its relative topics under it
    # Take this node's parameters from another node's section of params_file (a section keyed "sim"
    # does not reach the node /sim_1/sim); explicit ``parameters`` still win. ./nl launch only.
    params_section: str = ""

    @property
    def label(self) -> str:
        """Unique among the graph's nodes: the namespace joined to the name (its log file's name)."""
        ns = self.namespace.strip("/").replace("/", "_")
        return f"{ns}_{self.name}" if ns else self.name

    def ros_args(self) -> list[str]:
        args = ["--ros-args", "-r", f"__node:={self.name}"]
        if self.namespace:
            args += ["-r", f"__ns:=/{self.namespace.strip('/')}"]
        if self.params_file:
            args += ["--params-file", self.params_file]
        for k, v in self.parameters.items():
            args += ["-p", f"{k}:={_ros_value(v)}"]
        for a, b in self.remappings.items():
            args += ["-r", f"{a}:={b}"]
        return args


def _ros_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(_ros_value(x) for x in v) + "]"
    return str(v)


_SUBST = re.compile(r"\$\((arg|share|env) ([^)]+)\)")


def substitute(text: str, arguments: dict[str, str], share_of) -> str:
    """$(arg x), $(share pkg), $(env VAR): the launch substitutions we use."""

    def repl(m: re.Match) -> str:
        kind, what = m.group(1), m.group(2).strip()
        if kind == "arg":
            if what not in arguments:
                raise GraphError(f"graph uses $(arg {what}) but no argument '{what}' is declared")
            return str(arguments[what])
        if kind == "share":
            return str(share_of(what))
        return os.environ.get(what, "")

    for _ in range(5):  # arguments may refer to other substitutions
        new = _SUBST.sub(repl, text)
        if new == text:
            break
        text = new
    return text


def load_graph(path: Path, overrides: dict[str, str], share_of) -> tuple[dict[str, str], list[NodeSpec]]:
    try:
        doc = yaml.safe_load(Path(path).read_text()) or {}
    except FileNotFoundError:
        raise GraphError(f"graph description not found: {path}") from None
    except yaml.YAMLError as exc:
        raise GraphError(f"{path}: not valid YAML ({exc})") from None
    # shapes checked before use (a property test fed lists and scalars where mappings belong)
    if not isinstance(doc, dict):
        raise GraphError(f"{path}: expected a mapping with 'nodes' (and 'arguments'), got {type(doc).__name__}")
    args = doc.get("arguments") or {}
    if not isinstance(args, dict) or not all(isinstance(v, dict) or v is None for v in args.values()):
        raise GraphError(f"{path}: 'arguments' must map each name to {{default: value}}, got {args!r}")
    if not isinstance(doc.get("nodes") or [], list):
        raise GraphError(f"{path}: 'nodes' must be a list of node descriptions, got {doc.get('nodes')!r}")
    declared = {str(k): str((v or {}).get("default", "")) for k, v in args.items()}
    unknown = sorted(set(overrides) - set(declared))
    if unknown:
        raise GraphError(f"{path}: unknown launch argument(s) {', '.join(unknown)}; declared: {', '.join(sorted(declared))}")
    arguments = {**declared, **overrides}
    arguments = {k: substitute(v, arguments, share_of) for k, v in arguments.items()}
    nodes = []
    for i, raw in enumerate(doc.get("nodes") or []):
        if not isinstance(raw, dict):
            raise GraphError(f"{path}: nodes[{i}]: expected a mapping (package, executable, name, ...), got {raw!r}")
        try:
            spec = NodeSpec(**raw)
        except TypeError as exc:
            raise GraphError(f"{path}: nodes[{i}]: {exc}") from None
        for name, kind in (("parameters", dict), ("remappings", dict), ("params_file", (str, type(None))),
                           ("namespace", str), ("params_section", str), ("package", str), ("executable", str),
                           ("name", str), ("required", bool), ("delay_s", (int, float))):
            if not isinstance(getattr(spec, name), kind) or (name == "delay_s" and isinstance(spec.delay_s, bool)):
                raise GraphError(f"{path}: nodes[{i}]: field '{name}' has the wrong type: {getattr(spec, name)!r}")
        if spec.params_file:
            spec.params_file = substitute(spec.params_file, arguments, share_of)
        spec.parameters = {k: substitute(v, arguments, share_of) if isinstance(v, str) else v
                           for k, v in spec.parameters.items()}
        if spec.params_section:
            spec.parameters = {**_section(spec, path), **spec.parameters}
        nodes.append(spec)
    if not nodes:
        raise GraphError(f"{path}: no nodes")
    labels = [n.label for n in nodes]
    if len(set(labels)) != len(labels):
        raise GraphError(f"{path}: two nodes share a name and namespace: {sorted(labels)}")
    return arguments, nodes


def _section(spec: NodeSpec, path: Path) -> dict:
    """The flattened ros__parameters of ``spec.params_section`` in its params file ({} if it has none)."""
    pf = Path(spec.params_file or "")
    if not pf.is_file():
        if "__ARG_" in str(pf):  # ros2 launch resolves the file later: the section cannot be read here
            return {}
        raise GraphError(f"{path}: node {spec.label}: params_section {spec.params_section!r} needs a params_file, "
                         f"got {spec.params_file!r}")
    doc = yaml.safe_load(pf.read_text()) or {}
    section = (doc.get(spec.params_section) or {}).get("ros__parameters") or {}

    def flat(d: dict, prefix: str = "") -> dict:
        out = {}
        for k, v in d.items():
            out.update(flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
        return out

    return flat(section)
