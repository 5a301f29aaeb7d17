"""One status line for a running loop (``./nl up``; ``./nl launch ... --log-dir DIR``).

A small rclpy node in the launcher process listens to ``/learner_status``
(env steps, evaluation success, feedback applied, env steps per second) and
counts ``/neural_feedback`` messages (windows decoded, taken raw: nothing is
deserialised); :meth:`Progress.line` turns that into one line with an ETA
from ``total_steps``. The launcher redraws it in place on a terminal (or
prints it every ``period_s`` seconds to a pipe) while the nodes' full output
goes to log files.
"""

from __future__ import annotations

import math
import threading
import time

from neuroloop_nodes.loopback import use_loopback_dds

__all__ = ["Progress", "format_line"]

PHASE_NAMES = {0: "waiting", 1: "online", 2: "injecting", 3: "evaluating", 4: "done"}


def _eta(seconds: float) -> str:
    if not math.isfinite(seconds) or seconds < 0:
        return "--:--"
    m, s = divmod(int(round(seconds)), 60)
    h, m = divmod(m, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


def format_line(status: dict | None, windows: int, total_steps: int, elapsed_s: float) -> str:
    """status: the LearnerStatus fields (None before the first one)."""
    if status is None:
        return f"[loop] starting ({elapsed_s:.0f} s): waiting for the learner; windows decoded {windows:,}"
    steps = int(status["env_steps"]) + int(status["injected_steps"])
    rate = float(status["env_steps_per_second"])
    left = max(total_steps - steps, 0)
    eta = _eta(left / rate) if rate > 0 else "--:--"
    pct = f" ({100 * steps / total_steps:.0f} %)" if total_steps else ""
    succ = status["last_eval_success"]
    ev = "eval success -" if not math.isfinite(succ) else \
        f"eval success {succ:.2f} at {int(status['last_eval_env_steps']):,}"
    return (f"[loop] {steps:,}/{total_steps:,} env steps{pct} | {ev} | feedback applied {int(status['feedback_applied']):,}"
            f" | windows decoded {windows:,} | {rate:.0f} steps/s | ETA {eta} | {PHASE_NAMES.get(status['phase'], '?')}")


class Progress:
    """Listens in its own rclpy context (so it never touches another one) and a daemon thread."""

    def __init__(self, total_steps: int) -> None:
        self.total_steps = int(total_steps)
        self.status: dict | None = None
        self.windows = 0
        self.t0 = time.monotonic()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._ctx = None

    def start(self) -> "Progress":
        # ROS only when this runs: the module imports without a ROS environment
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        # ROS messages only when this runs: the module imports without a ROS environment
        from neuroloop_msgs.msg import LearnerStatus, NeuralFeedback
        # lazy: nodes.qos loads rclpy; importing this module does not
        from neuroloop_nodes.nodes.qos import LATCHED, TOPIC_FEEDBACK, TOPIC_STATUS, TRAINING_DATA

        use_loopback_dds()
        self._ctx = rclpy.Context()
        rclpy.init(context=self._ctx, signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node("nl_progress", context=self._ctx)
        fields = list(LearnerStatus.get_fields_and_field_types())

        def on_status(msg) -> None:
            self.status = {k: getattr(msg, k) for k in fields if k != "header"}

        def on_feedback(_raw) -> None:
            self.windows += 1

        node.create_subscription(LearnerStatus, "/" + TOPIC_STATUS, on_status, LATCHED)
        node.create_subscription(NeuralFeedback, "/" + TOPIC_FEEDBACK, on_feedback, TRAINING_DATA, raw=True)
        executor = SingleThreadedExecutor(context=self._ctx)
        executor.add_node(node)

        def spin() -> None:
            try:
                while not self._stop.is_set() and self._ctx.ok():
                    executor.spin_once(timeout_sec=0.1)
            except Exception:  # noqa: BLE001 - the status line is a convenience; never take the launch down
                pass
            finally:
                node.destroy_node()
                executor.shutdown()
                rclpy.try_shutdown(context=self._ctx)

        self._thread = threading.Thread(target=spin, name="nl_progress", daemon=True)
        self._thread.start()
        return self

    def line(self) -> str:
        return format_line(self.status, self.windows, self.total_steps, time.monotonic() - self.t0)

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=3)
