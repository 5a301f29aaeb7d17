"""numba, where it is installed: the few hot loops that numpy cannot express without a call per step.

``njit()`` returns numba's ``njit(cache=True)`` decorator, or None when numba is missing (or
NEUROLOOP_NO_JIT=1), so each caller keeps its numpy code as the fallback and the two can be
tested against each other.
"""

from __future__ import annotations

import os


def njit():
    if os.environ.get("NEUROLOOP_NO_JIT") == "1":
        return None
    try:
        # numba is optional: without it the NumPy path runs
        import numba
    except ImportError:
        return None
    return numba.njit(cache=True, nogil=True)
