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
    from neuroloop_nodes.agent.cpu import cpu_flags, cpu_model, torch_capability

    model = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    flags = cpu_flags() or set()
    info = {"cpu_model": model, "cpu_family_model": cpu_model(), "cpu_flags": [f for f in FLAGS_OF_INTEREST if f in flags],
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


def ros_env(log_dir: Path, domain_base: int = 60, domains: int = 30) -> dict[str, str]:
    """This checkout's ROS environment (ros2_ws/install/setup.bash) for benchmark processes: loopback
    discovery only, a domain of the benchmark's own, logs under ``log_dir``, no inherited LSLAPICFG."""
    import subprocess

    setup = Path(__file__).resolve().parents[1] / "ros2_ws/install/setup.bash"
    if not setup.is_file():
        sys.exit("ros2_ws is not built: run scripts/setup.sh first")
    out = subprocess.run(["bash", "-c", f"set +u; source {setup} && env -0"], capture_output=True, check=True).stdout
    env = dict(i.split("=", 1) for i in out.decode().split("\0") if "=" in i)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain_base + os.getpid() % domains),
               ROS_LOG_DIR=str(log_dir), PYTHONUNBUFFERED="1")
    env.pop("LSLAPICFG", None)
    return env


def _matmul_rate(n_iter: int = 1500) -> float:
    import time

    import torch

    torch.set_num_threads(1)
    a, w = torch.randn(256, 256), torch.randn(256, 256)
    for _ in range(50):
        a @ w
    t0 = time.perf_counter()
    for _ in range(n_iter):
        a @ w
    return 2 * 256 ** 3 * n_iter / (time.perf_counter() - t0) / 1e9


def core_scaling(processes: int | None = None, rounds: int = 5) -> dict:
    """The same one-thread 256x256 matmul loop in one process, then in one process per core at once,
    alternated ``rounds`` times (this VM's speed drifts within seconds, so only rounds compare): how much
    more work all the cores do together than one alone, the median over rounds. A graph of processes
    can gain over the in-process loop at most this much."""
    import multiprocessing as mp
    import statistics

    n = processes or os.cpu_count() or 1
    ratios, alone, together = [], [], []
    with mp.get_context("spawn").Pool(n) as pool:
        pool.map(_matmul_rate, [100] * n)  # start-up and imports out of the timing
        for _ in range(rounds):
            a = pool.apply(_matmul_rate)
            t = pool.map(_matmul_rate, [1500] * n)
            alone.append(a)
            together.append(sum(t))
            ratios.append(sum(t) / a)
    return {"processes": n, "rounds": rounds, "gflops_alone": statistics.median(alone),
            "gflops_all_together": statistics.median(together), "speedup_all_vs_one": statistics.median(ratios),
            "speedup_per_round": ratios}
