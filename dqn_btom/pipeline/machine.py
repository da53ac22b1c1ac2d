"""What machine a measurement ran on: every benchmark line and reproduction records it (the same seed
gives the same numbers on one machine, numbers within the seed spread across CPU models)."""

from __future__ import annotations

import os
import platform
from pathlib import Path


def cpu_model() -> str:
    """The CPU's model name, from ``/proc/cpuinfo`` where there is one."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def cores() -> int:
    """Cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def describe() -> str:
    """One line: CPU model, architecture, cores, Python."""
    return f"{cpu_model()}, {platform.machine()}, {cores()} cores, Python {platform.python_version()}"
