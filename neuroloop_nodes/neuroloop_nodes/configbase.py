"""Typed configuration sections: dataclasses with strict loading.

Why not a library: dataclasses already give types and defaults; what we add
is strict key checking with messages that name the offending key, which is
what users of sweeps and ROS parameters trip over.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import enum
import functools
import inspect
import io
import re
import textwrap
import tokenize
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T", bound="ConfigSection")


class ConfigError(ValueError):
    """A configuration value or key is invalid; the message names it."""


def yaml_problem(exc: yaml.YAMLError) -> str:
    """A YAML error in one line: what and where (PyYAML's own message spans several, with a caret)."""
    mark = getattr(exc, "problem_mark", None)
    what = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    if isinstance(exc, yaml.constructor.ConstructorError) and "tag" in str(what):
        what = f"{what} (tags that build objects are not read: plain YAML only)"
    return f"{what} at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else str(what)


def load_yaml_mapping(path: str | Path, what: str = "config file") -> dict:
    """A YAML file that must hold a mapping (empty: {}), read with the safe loader; any other
    content is a ConfigError naming the file and what it holds instead."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{what} not found: {path}") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: a directory, where a {what} (YAML) is expected") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file, where a {what} (YAML) is expected") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the {what}: {exc.strerror or exc}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {yaml_problem(exc)}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the {what} must hold a mapping of keys to values, got a "
                          f"{type(data).__name__}")
    return data


# The validators every config (the learner's sections, the nodes') uses, so errors read the same.
def check_range(name: str, value: float, lo: float | None = None, hi: float | None = None,
                lo_open: bool = False, hi_open: bool = False, hint: str = "") -> None:
    """ConfigError naming parameter ``name`` unless lo <= value <= hi (open ends with lo_open / hi_open);
    ``hint`` (e.g. "0 = no limit") is said after the value."""
    ok = True
    if lo is not None:
        ok &= value > lo if lo_open else value >= lo
    if hi is not None:
        ok &= value < hi if hi_open else value <= hi
    if not ok:
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        lo_s = "-inf" if lo is None else f"{lo:g}"
        hi_s = "inf" if hi is None else f"{hi:g}"
        raise ConfigError(f"parameter '{name}' must be in {left}{lo_s}, {hi_s}{right}, got {value!r}"
                          + (f" ({hint})" if hint else ""))


def check_choice(name: str, value: str, options: tuple[str, ...]) -> None:
    """ConfigError naming parameter ``name`` unless value is one of ``options``."""
    if value not in options:
        raise ConfigError(f"parameter '{name}' must be one of {list(options)}, got {value!r}")


def check_enum(name: str, value: str, kind: type[enum.Enum]) -> None:
    """ConfigError naming parameter ``name`` unless value is one of the (string) enum's values,
    which the message lists in words ("binary, ternary or continuous")."""
    values = [str(m.value) for m in kind]
    if value not in values:
        words = ", ".join(values[:-1]) + f" or {values[-1]}" if len(values) > 1 else values[0]
        raise ConfigError(f"parameter '{name}' must be {words}, got {value!r}")


def check_path(name: str, value: str, what: str = "a path", exists: bool = False) -> None:
    """ConfigError naming parameter ``name`` if it is empty (it must name ``what``), or with
    ``exists`` if nothing is there."""
    if not value:
        raise ConfigError(f"parameter '{name}' must name {what}, got ''")
    if exists and not Path(value).expanduser().exists():
        raise ConfigError(f"parameter '{name}': {what} {value!r} does not exist")


def check_regex(name: str, value: str) -> None:
    """ConfigError naming parameter ``name`` unless it compiles as a regular expression."""
    try:
        re.compile(value)
    except re.error as exc:
        raise ConfigError(f"parameter '{name}' is not a valid regular expression: {exc}") from None


@functools.lru_cache(maxsize=None)
def type_hints(cls: type) -> dict[str, Any]:
    """``typing.get_type_hints`` once per class: it re-evaluates every string annotation each call
    (``from __future__ import annotations``), which made expanding a sweep's presets take 30 s."""
    return typing.get_type_hints(cls)


@dataclasses.dataclass
class ConfigSection:
    """Base for config dataclasses. Subclasses override ``validate``.

    ``RENAMED`` (old name -> field) reads a renamed field's old name in files written before (config
    files, sweep sections); a command line refuses the old option and names the new one."""

    RENAMED: typing.ClassVar[dict[str, str]] = {}

    def validate(self) -> None:  # pragma: no cover - overridden
        pass

    def __post_init__(self) -> None:
        self._coerce()
        self.validate()

    def _coerce(self) -> None:
        hints = type_hints(type(self))
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            hint = hints.get(f.name)
            if hint is float and isinstance(v, int) and not isinstance(v, bool):
                setattr(self, f.name, float(v))
            elif hint is tuple or typing.get_origin(hint) is tuple:
                if isinstance(v, list):
                    setattr(self, f.name, tuple(v))

    @classmethod
    def from_dict(cls: type[T], data: dict[str, Any] | None, where: str = "") -> T:
        if data is not None and not isinstance(data, dict):  # e.g. `ddpg: 5` (found by a property test)
            raise ConfigError(f"parameter '{where or cls.__name__}' must be a mapping of its keys "
                              f"({', '.join(f.name for f in dataclasses.fields(cls))}), got {data!r}")
        data = dict(data or {})
        hints = type_hints(cls)
        names = {f.name: f for f in dataclasses.fields(cls)}
        prefix = f"{where}." if where else ""
        for old, new in cls.RENAMED.items():
            if old in data:
                if new in data:
                    raise ConfigError(f"{prefix}{old} is {prefix}{new}'s old name; give only {new}")
                data[new] = data.pop(old)
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise ConfigError(
                f"unknown configuration key(s) {', '.join(prefix + u for u in unknown)}; "
                f"valid keys of {cls.__name__}: {', '.join(sorted(names))}"
            )
        kwargs = {}
        for key, value in data.items():
            hint = hints[key]
            if isinstance(hint, type) and issubclass(hint, ConfigSection):
                kwargs[key] = hint.from_dict(value, where=prefix + key)
                continue
            kwargs[key] = _check_type(prefix + key, hint, value)
        try:
            return cls(**kwargs)
        except ConfigError:
            raise
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{cls.__name__}{' at ' + where if where else ''}: {exc}") from exc

    def to_dict(self) -> dict[str, Any]:
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, ConfigSection):
                v = v.to_dict()
            elif isinstance(v, tuple):
                v = list(v)
            elif hasattr(v, "value") and not isinstance(v, (int, float, str, bool)):
                v = v.value  # Enum
            out[f.name] = v
        return out

    @classmethod
    def from_yaml(cls: type[T], path: str | Path, key: str | None = None) -> T:
        path = Path(path)
        data = load_yaml_mapping(path)
        if key is not None:
            data = data.get(key, {})
            if not isinstance(data, dict):
                raise ConfigError(f"{path}: section {key!r} must be a mapping, got a {type(data).__name__}")
        try:
            return cls.from_dict(data)
        except ConfigError as exc:
            raise ConfigError(f"{path}: {exc}") from exc


def field_docs(cls: type) -> dict[str, str]:
    """The documentation of each field of a config dataclass, by field name.

    A field is documented by ``field(metadata={"doc": ...})`` or, as in most
    of our sections, by its comment: the trailing ``# ...`` on its line, else
    the ``# ...`` lines right above it. Inherited fields keep the docs of the
    class that defines them. Undocumented fields are absent.
    """
    docs: dict[str, str] = {}
    for klass in reversed([k for k in cls.__mro__ if dataclasses.is_dataclass(k)]):
        docs.update(_comment_docs(klass))
    for f in dataclasses.fields(cls):
        if f.metadata.get("doc"):
            docs[f.name] = str(f.metadata["doc"])
    return docs


@functools.lru_cache(maxsize=None)
def _comment_docs(klass: type) -> dict[str, str]:
    try:
        src = textwrap.dedent(inspect.getsource(klass))
    except (OSError, TypeError):  # no source (e.g. defined in a REPL)
        return {}
    comments: dict[int, str] = {}
    code_lines: set[int] = set()
    for tok in tokenize.generate_tokens(io.StringIO(src).readline):
        if tok.type == tokenize.COMMENT:
            comments[tok.start[0]] = tok.string.lstrip("#").strip()
        elif tok.type not in (tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT, tokenize.ENDMARKER):
            code_lines.add(tok.start[0])
    cdef = ast.parse(src).body[0]
    out: dict[str, str] = {}
    for node in getattr(cdef, "body", []):
        if not (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)):
            continue
        trailing = [comments[n] for n in range(node.lineno, (node.end_lineno or node.lineno) + 1) if n in comments]
        if trailing:
            out[node.target.id] = " ".join(trailing)
            continue
        above, n = [], node.lineno - 1
        while n in comments and n not in code_lines:
            above.insert(0, comments[n])
            n -= 1
        if above:
            out[node.target.id] = " ".join(above)
    return out


_YAML_BOOLS = {"true": True, "on": True, "yes": True, "false": False, "off": False, "no": False}


def _check_type(name: str, hint: Any, value: Any) -> Any:
    """Accept value if it fits hint (ints are fine for floats); else ConfigError."""
    origin = typing.get_origin(hint)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"parameter '{name}' must be a number, got {value!r}")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"parameter '{name}' must be an integer, got {value!r}")
        return value
    if hint is bool:
        if isinstance(value, str) and value.lower() in _YAML_BOOLS:  # --set key=on, kept as text (loop/cli_config.py)
            return _YAML_BOOLS[value.lower()]
        if not isinstance(value, bool):
            raise ConfigError(f"parameter '{name}' must be true or false, got {value!r}")
        return value
    if hint is str:
        if isinstance(value, bool):
            raise ConfigError(f"parameter '{name}' must be a string, got {value!r} (YAML reads an unquoted off, on, "
                              "no or yes as a boolean: quote it, e.g. \"off\")")
        if not isinstance(value, str):
            raise ConfigError(f"parameter '{name}' must be a string, got {value!r}")
        return value
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"parameter '{name}' must be a list, got {value!r}")
        args = typing.get_args(hint)
        if args and args[-1] is not Ellipsis and len(args) != len(value):
            raise ConfigError(f"parameter '{name}' must have {len(args)} elements, got {len(value)}")
        return tuple(value)
    if isinstance(hint, type) and issubclass(hint, __import__("enum").Enum):
        try:
            return hint(value)
        except ValueError:
            raise ConfigError(
                f"parameter '{name}' must be one of {[m.value for m in hint]}, got {value!r}"
            ) from None
    return value


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _bool_option(text: str) -> bool:
    if text.lower() in ("true", "1", "yes", "on"):
        return True
    if text.lower() in ("false", "0", "no", "off"):
        return False
    raise ValueError(text)  # argparse names the option and the value


_bool_option.__name__ = "true|false"  # what argparse prints for a bad value


def add_config_options(parser, cls: type, title: str = "", skip: tuple[str, ...] = (), prefix: str = "") -> list[str]:
    """One ``--field-name`` option per scalar field of a config section, as a group of ``parser``: the
    type and default come from the dataclass, the help from :func:`field_docs`, so no command line
    restates a field by hand. The options default to None (given or not is known);
    :func:`config_from_options` builds the section, whose ``validate`` names a bad value. Returns the
    flags added. Non-scalar fields (tuples, sections) are left to ``--set``. ``prefix`` (``"video_"``)
    names a section's options where a command has another section's or its own of the same names."""
    docs, hints = field_docs(cls), type_hints(cls)  # the fields' defaults, not cls(): a bag player's has no bag
    group = parser.add_argument_group(title or cls.__name__, (cls.__doc__ or "").strip().split("\n\n")[0] or None)
    flags = []
    for f in dataclasses.fields(cls):
        kind = {int: int, float: float, str: str, bool: _bool_option}.get(hints[f.name])
        if f.name in skip or kind is None:
            continue
        value = f.default
        group.add_argument(_flag(prefix + f.name), dest=prefix + f.name, type=kind, default=None,
                           metavar=kind.__name__.upper() if kind is not _bool_option else "true|false",
                           help=f"{docs.get(f.name, '')} (default: {value})".strip().replace("%", "%%"))
        flags.append(_flag(prefix + f.name))
    for old, new in cls.RENAMED.items():
        if any(f.name == new and f.name not in skip for f in dataclasses.fields(cls)):
            group.add_argument(_flag(prefix + old), action=_Renamed, nargs="?", help=argparse.SUPPRESS,
                               renamed_to=_flag(prefix + new))
    return flags


class _Renamed(argparse.Action):
    """An old option's name: refused, naming the new one (a command line is typed now, not read from old files)."""

    def __init__(self, *args, renamed_to: str, **kw) -> None:
        super().__init__(*args, **kw)
        self.renamed_to = renamed_to

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        parser.error(f"{option_string} is now {self.renamed_to}")


def given_values(args, cls: type, prefix: str = "") -> dict[str, Any]:
    """Field name -> value of ``cls``'s options that were given on the command line."""
    return {f.name: getattr(args, prefix + f.name) for f in dataclasses.fields(cls)
            if getattr(args, prefix + f.name, None) is not None}


def config_from_options(args, cls: type[T], where: str = "", prefix: str = "") -> T:
    """The section from the options :func:`add_config_options` added (the given ones; the rest its defaults)."""
    return cls.from_dict(given_values(args, cls, prefix), where)


def given_options(args, cls: type) -> list[str]:
    """The flags of ``cls``'s options that were given on the command line."""
    return [_flag(f.name) for f in dataclasses.fields(cls) if getattr(args, f.name, None) is not None]
