"""Which precision the networks run in: float32 everywhere, bfloat16 autocast where the CPU runs it
natively (AVX512-BF16 or AMX), ``auto`` choosing between them at start.

Emulated bfloat16 (a CPU without those instructions) computes the same thing several times slower, so
training refuses it in one line; a trained bfloat16 checkpoint still acts anywhere.
"""

from __future__ import annotations

from pathlib import Path

PRECISIONS = ("float32", "bfloat16", "auto")
_NATIVE_FLAGS = ("avx512_bf16", "amx_bf16")


def cpu_flags(cpuinfo: str | None = None) -> set[str]:
    """The CPU's instruction-set flags, from ``/proc/cpuinfo`` (or ``cpuinfo``); empty where unreadable."""
    if cpuinfo is None:
        try:
            cpuinfo = Path("/proc/cpuinfo").read_text()
        except OSError:
            return set()
    return {flag for line in cpuinfo.splitlines() if line.startswith("flags") for flag in line.split()}


def native_bfloat16(cpuinfo: str | None = None) -> bool:
    """Whether this CPU runs bfloat16 natively (the flags of ``/proc/cpuinfo``; False where unreadable)."""
    flags = cpu_flags(cpuinfo)
    return any(flag in flags for flag in _NATIVE_FLAGS)


def trainable_precisions() -> tuple[str, ...]:
    """The precisions a run can train in on this CPU: float32, and bfloat16 where it is native."""
    return ("float32", "bfloat16") if native_bfloat16() else ("float32",)


def resolve(precision: str, native: bool | None = None) -> str:
    """``auto`` becomes bfloat16 on a CPU with native bfloat16 and float32 elsewhere; the others stay."""
    if precision not in PRECISIONS:
        raise ValueError(f"dqn.precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    if precision != "auto":
        return precision
    return "bfloat16" if (native_bfloat16() if native is None else native) else "float32"


def for_training(precision: str, native: bool | None = None) -> str:
    """The precision a training run uses; explicit bfloat16 on a CPU without it fails in one line."""
    native = native_bfloat16() if native is None else native
    if precision == "bfloat16" and not native:
        raise ValueError(
            "dqn.precision=bfloat16 needs a CPU with native bfloat16 (AVX512-BF16 or AMX) and this one has "
            "neither: use float32, or auto to pick bfloat16 only where it is native"
        )
    return resolve(precision, native)
