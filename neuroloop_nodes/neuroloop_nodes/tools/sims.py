"""How many simulated robots `./nl up` runs: two only where the second has a core of its own.

On 2 cores the graph's learner (a core) and sim (most of another) leave none: two sims ran at 0.89x
the env steps per second of one (docs/results/bench/speed.json ``graph_two_sims_vs_one``, a 2-core
EPYC). With at least ``TWO_SIMS_MIN_CORES`` cores the second sim and the recorder, replay and
decoder have cores beside the learner and the first sim, so ``loop_2sims`` is chosen; below, never.

    python -m neuroloop_nodes.tools.sims        # prints the graph name; the reason goes to stderr
"""

from __future__ import annotations

import os
import sys

__all__ = ["TWO_SIMS_MIN_CORES", "usable_cores", "sims_for", "graph_for"]

TWO_SIMS_MIN_CORES = 4


def usable_cores() -> int:
    """The cores this process may run on (its affinity mask: a container's or taskset's limit)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def sims_for(cores: int) -> int:
    return 2 if cores >= TWO_SIMS_MIN_CORES else 1


def graph_for(cores: int) -> tuple[str, str]:
    """(graph name under neuroloop_nodes/launch/, the reason in one line)."""
    n = sims_for(cores)
    if n == 2:
        return "loop_2sims", (f"{cores} cores: two simulated robots (loop_2sims); the second has a core of its own "
                              f"(at least {TWO_SIMS_MIN_CORES})")
    return "loop", (f"{cores} core(s): one simulated robot (loop); a second pays only with a core of its own "
                    f"(at least {TWO_SIMS_MIN_CORES}; on 2 cores two ran at 0.89x one)")


def main() -> int:
    graph, why = graph_for(usable_cores())
    print(f"nl: {why}", file=sys.stderr)
    print(graph)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
