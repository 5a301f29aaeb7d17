"""Whether this CPU runs bfloat16 matmuls natively (``ddpg.precision: bf16``).

bf16 autocast only pays where the CPU multiplies bfloat16 in hardware: AMX
(``amx_bf16``, Sapphire Rapids and later) or AVX512-BF16 (``avx512_bf16``).
Elsewhere oneDNN emulates it: on an AMD EPYC with AVX2 only, the HER
schedule ran at 11.5 env steps/s in bf16 against 174 in fp32 (23x slower,
``benchmarks/bench_learner.py --threads 1``). ``torch.backends.cpu.get_cpu_capability()``
reports the vector ISA torch dispatches to (AVX2, AVX512, ...) but not these
flags, so they are read from ``/proc/cpuinfo``.
"""

from __future__ import annotations

import platform
from pathlib import Path

NATIVE_BF16_FLAGS = ("amx_bf16", "avx512_bf16")


def _read_cpuinfo(cpuinfo: str | None) -> str | None:
    """The text given, else /proc/cpuinfo's; None where it cannot be read (not Linux)."""
    if cpuinfo is not None:
        return cpuinfo
    try:
        return Path("/proc/cpuinfo").read_text()
    except OSError:
        return None


def cpu_flags(cpuinfo: str | None = None) -> set[str] | None:
    """The CPU's feature flags (from /proc/cpuinfo text, or the file), None where unknown (not Linux)."""
    cpuinfo = _read_cpuinfo(cpuinfo)
    if cpuinfo is None:
        return None
    for line in cpuinfo.splitlines():
        key, _, value = line.partition(":")
        if key.strip() in ("flags", "Features"):
            return set(value.split())
    return None


def cpu_name(cpuinfo: str | None = None) -> str:
    """The CPU as results name it, e.g. "AMD EPYC, AVX-512 + BF16": runs compare only within one."""

    cpuinfo = _read_cpuinfo(cpuinfo) or ""
    model = next((line.split(":", 1)[1].strip() for line in cpuinfo.splitlines() if line.startswith("model name")),
                 platform.processor())
    flags = cpu_flags(cpuinfo) or set()
    isa = "AVX-512" if "avx512f" in flags else ("AVX2" if "avx2" in flags else "SSE")
    extra = [n for n, f in (("BF16", "avx512_bf16"), ("AMX", "amx_tile")) if f in flags]
    return f"{model}, {isa}{(' + ' + ' + '.join(extra)) if extra else ''}"


def cpu_model(cpuinfo: str | None = None) -> str:
    """The CPU's family, model and stepping, e.g. "AMD EPYC, family 25 model 1 stepping 1".

    cpu_name() is the same for two EPYC generations with AVX2 (family 23 and 25 both read
    "AMD EPYC, AVX2"), so runs record this beside it (cpu.txt) and tables refuse to mix two."""
    first = (_read_cpuinfo(cpuinfo) or "").split("\n\n", 1)[0]
    info = {k.strip(): v.strip() for k, _, v in (line.partition(":") for line in first.splitlines())}
    parts = [f"{key} {info[field]}" for key, field in (("family", "cpu family"), ("model", "model"),
                                                       ("stepping", "stepping")) if field in info]
    return f"{info.get('model name', platform.processor())}, {' '.join(parts) or 'family unknown'}"


def torch_capability() -> str:
    try:
        # torch (about a second to import) only where a network runs
        import torch

        return str(torch.backends.cpu.get_cpu_capability())
    except Exception:  # noqa: BLE001 - only for the message
        return "unknown"


def bf16_problem(flags: set[str] | None = None, capability: str | None = None) -> str | None:
    """Why bf16 autocast would be slow here, or None when the CPU multiplies bf16 natively.

    ``flags`` default to this machine's (``cpu_flags()``); pass them to test.
    """
    flags = cpu_flags() if flags is None else flags
    cap = torch_capability() if capability is None else capability
    if flags is None:
        return (f"cannot tell whether this CPU has AMX or AVX512-BF16 (no /proc/cpuinfo flags; torch CPU "
                f"capability {cap}); without them bf16 is emulated and was measured 23x slower than fp32")
    found = [f for f in NATIVE_BF16_FLAGS if f in flags]
    if found:
        return None
    return (f"this CPU has neither AMX nor AVX512-BF16 (no {' / '.join(NATIVE_BF16_FLAGS)} in /proc/cpuinfo; "
            f"torch CPU capability {cap}), so bfloat16 matmuls are emulated: measured 23x slower than fp32 on an "
            "AVX2-only AMD EPYC (HER schedule 11.5 vs 174 env steps/s); use ddpg.precision: fp32")
