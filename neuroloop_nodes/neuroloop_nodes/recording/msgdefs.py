"""Message definitions and type hashes from the ament index, without rclpy.

rosbag2 embeds, per type, a ``ros2msg`` schema: the type's ``.msg`` text, then
for every type it depends on (each once, depth first, dependencies of a type
sorted by name) a line of 80 ``=``, a line ``MSG: pkg/Type`` and that type's
``.msg`` text. The ``.msg`` files live in ``<prefix>/share/<pkg>/msg/`` of every
prefix on ``AMENT_PREFIX_PATH``; the RIHS01 type hash is in the ``<Type>.json``
beside them (``type_hashes[0]``).
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

SEPARATOR = "=" * 80
PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})


class DefinitionNotFound(LookupError):
    """A type's .msg file is not in any ament prefix."""


def split_type(name: str) -> tuple[str, str]:
    """'pkg/msg/Type' or 'pkg/Type' -> ('pkg', 'Type')."""
    parts = name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ValueError(f"not a message type name: {name!r} (expected pkg/msg/Type)")


def full_name(name: str) -> str:
    pkg, typ = split_type(name)
    return f"{pkg}/msg/{typ}"


def dependencies(text: str, package: str) -> list[str]:
    """Types ('pkg/Type') that the fields of a .msg text refer to, in order, each once."""
    out: list[str] = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        token = line.split()[0]
        rest = line[len(token):].strip()
        if "=" in rest.split()[0] if rest else False:
            continue  # constant: primitives only
        base = re.sub(r"\[.*\]$", "", token)
        base = re.sub(r"<=\d+$", "", base)
        if base in PRIMITIVES:
            continue
        if "/" in base:
            pkg, typ = split_type(base)
        elif base == "Header":
            pkg, typ = "std_msgs", "Header"
        else:
            pkg, typ = package, base
        dep = f"{pkg}/{typ}"
        if dep not in out:
            out.append(dep)
    return out


def ament_prefixes() -> list[Path]:
    return [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]


@dataclass(frozen=True)
class TypeDefinition:
    name: str  # pkg/msg/Type
    text: str  # the full concatenated ros2msg definition
    type_hash: str  # RIHS01_..., '' when unknown


class MessageDefinitions:
    """Finds and caches .msg texts, full ros2msg definitions and type hashes."""

    def __init__(self, prefixes: list[Path] | None = None) -> None:
        self.prefixes = [Path(p) for p in prefixes] if prefixes is not None else ament_prefixes()
        self._texts: dict[str, str] = {}
        self._defs: dict[str, TypeDefinition] = {}

    def _find(self, pkg: str, typ: str, suffix: str) -> Path | None:
        for prefix in self.prefixes:
            p = prefix / "share" / pkg / "msg" / f"{typ}{suffix}"
            if p.is_file():
                return p
        return None

    def msg_text(self, name: str) -> str:
        pkg, typ = split_type(name)
        key = f"{pkg}/{typ}"
        if key not in self._texts:
            path = self._find(pkg, typ, ".msg")
            if path is None:
                raise DefinitionNotFound(
                    f"no {pkg}/msg/{typ}.msg under share/ of any AMENT_PREFIX_PATH entry "
                    f"({os.pathsep.join(map(str, self.prefixes)) or 'empty'}); is {pkg} built and sourced?")
            self._texts[key] = path.read_text()
        return self._texts[key]

    def type_hash(self, name: str) -> str:
        pkg, typ = split_type(name)
        path = self._find(pkg, typ, ".json")
        if path is None:
            return ""
        try:
            hashes = json.loads(path.read_text()).get("type_hashes", [])
        except ValueError:
            return ""
        want = f"{pkg}/msg/{typ}"
        for h in hashes:
            if h.get("type_name") == want:
                return str(h.get("hash_string", ""))
        return ""

    def definition(self, name: str) -> TypeDefinition:
        """The full ros2msg definition of a type, as rosbag2 writes it into MCAP schemas."""
        full = full_name(name)
        if full in self._defs:
            return self._defs[full]
        pkg, typ = split_type(name)
        root = self.msg_text(full)
        parts = [root.rstrip("\n")]
        seen = {f"{pkg}/{typ}"}

        def visit(text: str, package: str) -> None:
            for dep in sorted(dependencies(text, package)):
                if dep in seen:
                    continue
                seen.add(dep)
                dep_text = self.msg_text(dep)
                parts.append(f"{SEPARATOR}\nMSG: {dep}\n{dep_text.rstrip(chr(10))}")
                visit(dep_text, split_type(dep)[0])

        visit(root, pkg)
        d = TypeDefinition(full, "\n".join(parts) + "\n", self.type_hash(full))
        self._defs[full] = d
        return d
