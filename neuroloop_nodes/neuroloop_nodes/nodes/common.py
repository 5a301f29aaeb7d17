"""What every NeuroLoop node shares: typed, documented parameters, a clean main loop, QoS and message helpers.

Parameters are declared from the node's ConfigSection dataclass, so the ROS
parameters, the YAML files and the core's configuration are one model: a
wrong type or an unknown name fails at start-up with the parameter's name.
Each parameter's ``ParameterDescriptor.description`` is the field's
documentation (``configbase.field_docs``), so ``ros2 param describe`` shows it.

Loop-wide settings (``LOOP_WIDE``) are given once, in the parameters
file's ``/**`` section, which ROS applies to every node: a node declares
those it uses, under the same name, and ignores the others.
"""

from __future__ import annotations

import dataclasses
import faulthandler
import importlib
import json
import signal
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from neuroloop_nodes.configbase import ConfigError, ConfigSection, field_docs, type_hints
from neuroloop_nodes.loopback import use_loopback_dds
from neuroloop_nodes.recording.qos_profiles import QosSpec

EXIT_BAD_CONFIG = 2

# Settings of the whole loop, given once (loop.yaml's /** section); nodes use these names for them.
LOOP_WIDE = ("env_id", "max_episode_steps", "seed", "granularity", "interaction_task", "feedback.mode")


def parameter_fields(cls: type[ConfigSection], prefix: str = "", exclude: tuple[str, ...] = (),
                     docs: dict[str, str] | None = None) -> list[tuple[str, Any, str]]:
    """(dotted name, default, description) of each parameter a config class declares.

    Nested sections become dotted names; ``exclude`` drops dotted names (they
    keep their defaults); ``docs`` supplies descriptions by dotted name where
    a field has no documentation of its own.
    """
    hints = type_hints(cls)
    own = field_docs(cls)
    out: list[tuple[str, Any, str]] = []
    for f in dataclasses.fields(cls):
        name = prefix + f.name
        if name in exclude:
            continue
        hint = hints[f.name]
        if isinstance(hint, type) and issubclass(hint, ConfigSection):
            out += parameter_fields(hint, name + ".", exclude, docs)
            continue
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
            default = f.default_factory()  # type: ignore[misc]
        else:
            raise TypeError(f"{cls.__name__}.{f.name} needs a default to be a ROS parameter")
        if hasattr(default, "value") and not isinstance(default, (int, float, str, bool)):
            default = default.value  # Enum -> its string
        if isinstance(default, tuple):
            default = list(default)
        out.append((name, default, own.get(f.name) or (docs or {}).get(name, "")))
    return out


def _unflatten(values: dict[str, Any]) -> dict[str, Any]:
    nested: dict[str, Any] = {}
    for key, value in values.items():
        parts = key.split(".")
        d = nested
        for p in parts[:-1]:
            d = d.setdefault(p, {})
        d[parts[-1]] = value
    return nested


def declare_config(node: Node, cls: type[ConfigSection], exclude: tuple[str, ...] = (),
                   docs: dict[str, str] | None = None, mapping: str = ""):
    """Declare one ROS parameter per config field (described by its documentation) and
    return the validated config.

    Raises ConfigError naming the parameter for unknown names, wrong types
    and out-of-range values. Loop-wide names a node does not use are ignored.
    ``mapping``: a text field whose value may instead be given as nested keys (``decoder_params:
    {fitting: calibrated}`` in a parameters file, ``decoder_params.fitting`` to ROS): their names are
    the consumer's own (a decoder's typed section checks them), so they are declared as given and
    handed over as the mapping text the field takes.
    """
    fields = parameter_fields(cls, exclude=exclude, docs=docs)
    known = {name for name, _, _ in fields}
    overrides = getattr(node, "_parameter_overrides", {})
    nested = {n[len(mapping) + 1:]: getattr(p, "value", p) for n, p in overrides.items()
              if mapping and n.startswith(mapping + ".")}
    unknown = sorted(n for n in overrides if n not in known and n != "use_sim_time" and n not in LOOP_WIDE
                     and not (mapping and n.startswith(mapping + ".")))
    if unknown:
        raise ConfigError(
            f"unknown parameter(s) for node '{node.get_name()}': {', '.join(unknown)}; "
            f"valid: {', '.join(sorted(known))}"
        )
    values: dict[str, Any] = {}
    for name, default, doc in fields:
        # Dynamic typing here; the dataclass does the type check with a clear message.
        desc = ParameterDescriptor(description=doc, dynamic_typing=True)
        param = node.declare_parameter(name, default, desc)
        v = param.value
        if isinstance(v, (list, tuple)) or type(v).__name__ == "array":
            v = list(v)
        if isinstance(default, str) and isinstance(v, (int, float)) and not isinstance(v, bool):
            v = str(v)  # `-p participants:=001` arrives as the integer 1; the field is text
        values[name] = v
    for key, v in nested.items():
        node.declare_parameter(f"{mapping}.{key}", v, ParameterDescriptor(
            description=f"{mapping}: the keyword argument {key}", dynamic_typing=True))
    if nested:
        if values.get(mapping):
            raise ConfigError(f"parameter '{mapping}' is given twice: as text ({values[mapping]!r}) and as the keys "
                              f"{', '.join(f'{mapping}.{k}' for k in sorted(nested))}; give one")
        values[mapping] = json.dumps({k: list(v) if type(v).__name__ == "array" or isinstance(v, tuple) else v
                                      for k, v in nested.items()})
    return cls.from_dict(_unflatten(values))


def to_rclpy(q: QosSpec) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=q.depth,
                      reliability=ReliabilityPolicy[q.reliability.upper()],
                      durability=DurabilityPolicy[q.durability.upper()])


def message_class(type_name: str):
    """'pkg/msg/Type' -> the Python message class (raises ImportError/AttributeError)."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def drain(sub, limit: int = 1000) -> list:
    """Messages already waiting on a subscription, taken without another executor round trip.

    The executor hands a callback one message per wait; a burst then costs a
    full spin per message. Falls back to nothing extra if rclpy lacks the API.
    """
    take = getattr(getattr(sub, "handle", None), "take_message", None)
    out: list = []
    if take is None:
        return out
    for _ in range(limit):
        with sub.handle:
            taken = take(sub.msg_type, sub.raw)
        if taken is None:
            break
        out.append(taken[0])
    return out


def limit_threads() -> None:
    """One BLAS/OpenMP thread per node: several nodes share two cores, and
    spinning worker threads of tiny matmuls steal them from each other."""
    try:
        # threadpoolctl only to cap the BLAS threads here
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:  # pragma: no cover - threadpoolctl comes with scikit-learn
        pass
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


class StopRequested:
    """Set by SIGINT/SIGTERM; long-running callbacks may poll ``is_set()``."""

    event = threading.Event()

    @classmethod
    def is_set(cls) -> bool:
        return cls.event.is_set()


def _request_stop(signum, frame) -> None:
    StopRequested.event.set()


def _wait_for_acks(node: Node, timeout_s: float = 1.0) -> None:
    """Before a node goes, let its reliable publishers deliver what they sent: a destroyed
    writer drops samples a slower reader (e.g. the recorder) has not acknowledged yet."""

    deadline = time.monotonic() + timeout_s
    for pub in list(node.publishers):
        left = deadline - time.monotonic()
        if left <= 0:
            break
        try:
            pub.wait_for_all_acked(Duration(seconds=left))
        except Exception:  # noqa: BLE001 - best effort on the way out
            pass


def run_node(make_node: Callable[[], Node], args: list[str] | None = None) -> int:
    """rclpy.init, spin until Ctrl-C/SIGTERM, shut down cleanly; returns the exit code.

    We handle the signals ourselves and spin in short slices: rclpy's own
    handlers lost a signal that arrived between node construction and
    spin() (seen as a hang or exit 1 in about 1 of 20 starts).
    """
    use_loopback_dds()  # before rclpy.init: the DDS sockets bind loopback only
    faulthandler.enable()  # a crash in native code (rcl, DDS, MuJoCo) prints the Python stack to stderr
    StopRequested.event.clear()
    signal.signal(signal.SIGINT, _request_stop)
    signal.signal(signal.SIGTERM, _request_stop)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    executor = SingleThreadedExecutor()
    node = None
    code = 0
    try:
        node = make_node()
        limit_threads()
        executor.add_node(node)
        while not StopRequested.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except ConfigError as exc:
        print(f"[ERROR] invalid configuration: {exc}", file=sys.stderr, flush=True)
        code = EXIT_BAD_CONFIG
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SystemExit as exc:  # a node ends itself (e.g. the learner when done): its code is ours
        code = int(exc.code or 0)
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if callable(close):
                close()
            _wait_for_acks(node)
            # Out of the executor before it is destroyed: destroying a node the
            # executor still holds segfaulted in rcl about 1 in 40 stops under load.
            executor.remove_node(node)
        executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
