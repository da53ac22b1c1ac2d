"""What machine a measurement ran on: every benchmark line and reproduction records it (the same seed
gives the same numbers on one CPU type, other runs on another: :mod:`dqn_btom.pipeline.fingerprint`)."""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path
from typing import Any

from dqn_btom.dqn.precision import cpu_flags, native_bfloat16
from dqn_btom.pipeline import fingerprint, runs


def cpu_model() -> str:
    """The CPU's model name, from ``/proc/cpuinfo`` where there is one."""
    return fingerprint.cpu_fields().get("model name") or platform.processor() or "unknown CPU"


def cores() -> int:
    """Cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def vector_units(cpuinfo: str | None = None) -> str:
    """The widest vector extension and native bfloat16, if any ("AVX-512, BF16"): one CPU model name
    ("AMD EPYC") covers generations from AVX2 to AVX-512 with bfloat16, which train at different speeds."""
    flags = cpu_flags(cpuinfo)
    widest = next((name for flag, name in (("avx512f", "AVX-512"), ("avx2", "AVX2")) if flag in flags), None)
    units = [widest] if widest else []
    if native_bfloat16(cpuinfo):
        units.append("BF16" + (" + AMX" if "amx_bf16" in flags else ""))
    return ", ".join(units) or "no AVX2"


def describe() -> str:
    """One line: CPU model, architecture, its vector units, cores, Python."""
    return (
        f"{cpu_model()}, {platform.machine()}, {vector_units()}, {cores()} cores, "
        f"Python {platform.python_version()}"
    )


def trained_on() -> dict[str, Any]:
    """What a run records of the machine that trains it (its ``config.yaml``'s ``trained_on``)."""
    return {"machine": describe(), "cpu": fingerprint.cpu_id(), "numerics": fingerprint.numerics()}


def stamped(record: dict[str, Any], started: float) -> dict[str, Any]:
    """``record`` with the wall time since ``started`` (``time.perf_counter``), the machine, its CPU's
    family and model and its numerics' hashes (:mod:`dqn_btom.pipeline.fingerprint`: the machine line
    alone does not tell whether a seed gives the same runs), and the time it finished."""
    return {
        **record,
        "wall_time_s": time.perf_counter() - started,
        **trained_on(),
        "finished_at": time.strftime("%Y-%m-%d %H:%M:%S"),
    }


def write_record(path: str | Path, record: dict[str, Any], started: float) -> dict[str, Any]:
    """:func:`stamped` ``record``, written as JSON to ``path`` (its folder made if missing); returned."""
    record = stamped(record, started)
    runs.write_atomic(path, json.dumps(record, indent=1) + "\n")
    return record
