"""What machine a benchmark ran on, for its --json output: the CPU model and the capabilities that
decide which speed options pay off (AVX2 / AVX-512 / AVX512-BF16 / AMX), cores, library versions."""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "neuroloop_nodes"))

FLAGS_OF_INTEREST = ("avx2", "fma", "avx512f", "avx512_vnni", "avx512_bf16", "amx_bf16", "amx_tile")


def machine_info() -> dict:
    from neuroloop_nodes.agent.cpu import cpu_flags, torch_capability

    model = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    flags = cpu_flags() or set()
    info = {"cpu_model": model, "cpu_flags": [f for f in FLAGS_OF_INTEREST if f in flags],
            "torch_cpu_capability": torch_capability(), "cores": os.cpu_count(),
            "affinity_cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
            "python": platform.python_version(), "load_average_1min": os.getloadavg()[0]}
    for mod in ("numpy", "torch", "sklearn", "mujoco", "stable_baselines3"):
        m = sys.modules.get(mod)
        if m is not None:
            info[mod] = getattr(m, "__version__", "?")
    return info


def describe(info: dict) -> str:
    return (f"{info['cpu_model']} ({', '.join(info['cpu_flags']) or 'no AVX2'}; torch dispatches "
            f"{info['torch_cpu_capability']}), {info['cores']} cores, load {info['load_average_1min']:.2f}")


def write_json(path: str | None, figures: dict) -> None:
    """Write a benchmark's figures (its --json FILE), creating the folder; nothing when path is None."""
    if path:
        import json

        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(figures, indent=2, default=str))
