"""Run folders keyed by what made them: reuse a finished run, resume an interrupted one, retrain a stale one.

A run's key is a hash of its resolved config (minus the keys that change how, not what, it computes:
threads, progress, resume, reuse and the evaluation entry point's keys) and of the files it reads (a
trained ACC's checkpoint, by content). ``config.yaml`` records the key; ``metrics.json`` marks a
finished run.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import time
from enum import Enum
from pathlib import Path
from typing import Any

import yaml

from dqn_btom.envs.shield_perception import PERCEPTION_FILE

# Root keys that do not change a run's results (threads may change the last bits of a float, not the run).
_NOT_KEYED = ("threads", "progress", "resume", "reuse", "checkpoint", "episodes")
OUTPUTS = ("tensorboard", "checkpoints", "metrics.json", "train_summary.json", "config.yaml", "job.json")


class RunState(Enum):
    NEW = "new"  # no run here, or one of another config: train from scratch
    PARTIAL = "partial"  # this config, interrupted after a checkpoint: resume
    FINISHED = "finished"  # this config, evaluated: reuse


def file_digest(path: str | Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def inputs_of(resolved: dict[str, Any]) -> dict[str, str]:
    """The files a run reads, by content: a retrained ACC (or its shield's perception, beside it) makes
    its ACCA runs stale."""
    path = (resolved.get("agent") or {}).get("acc_checkpoint")
    if not (path and Path(path).is_file()):
        return {}
    found = {"acc_checkpoint_sha256": file_digest(path)}
    beside = Path(path).parent / PERCEPTION_FILE
    if beside.is_file():
        found["acc_perception_sha256"] = file_digest(beside)
    return found


def run_key(resolved: dict[str, Any], inputs: dict[str, str]) -> str:
    keyed = {k: v for k, v in resolved.items() if k not in _NOT_KEYED}
    text = json.dumps({"config": keyed, "inputs": inputs}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def checkpoint_record(checkpoint: str | Path, command: str) -> dict[str, Any]:
    """The ``config.yaml`` of the run a checkpoint (``<run>/checkpoints/<name>.pt``) belongs to: the
    overrides and the config that trained it; ValueError in one line where there is none."""
    saved = Path(checkpoint).parent.parent / "config.yaml"
    if not saved.is_file():
        raise ValueError(f"{saved} not found: {command} needs the checkpoint's run folder")
    return yaml.safe_load(saved.read_text())


def recorded_key(run_dir: Path) -> str | None:
    path = run_dir / "config.yaml"
    if not path.is_file():
        return None
    try:
        return (yaml.safe_load(path.read_text()) or {}).get("key")
    except yaml.YAMLError:
        return None


def state_of(run_dir: Path, key: str) -> RunState:
    if recorded_key(run_dir) != key:
        return RunState.NEW
    if (run_dir / "metrics.json").is_file():
        return RunState.FINISHED
    if (run_dir / "checkpoints" / "last.pt").is_file():
        return RunState.PARTIAL
    return RunState.NEW


def clear(run_dir: Path) -> None:
    """Remove a previous run's outputs (only ours), so a fresh run's curves never mix with old ones."""
    for name in OUTPUTS:
        path = run_dir / name
        if path.is_dir():
            shutil.rmtree(path)
        elif path.exists():
            path.unlink()


def portable(value: Any, checkout: Path | None = None) -> Any:
    """The same structure with every path under ``checkout`` (the working directory by default) written
    relative to it, inside longer strings too: what ``results/`` records reruns from any clone."""
    root = str((checkout or Path.cwd()).resolve())
    if isinstance(value, str):
        return "." if value == root else value.replace(root + "/", "")
    if isinstance(value, dict):
        return {k: portable(v, checkout) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [portable(v, checkout) for v in value]
    return value


def finite(value: Any) -> Any:
    """The same structure with NaN and infinities as None: strict JSON (no interval succeeded, say)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    return value


def stamped(root: str | Path, name: str) -> Path:
    """A new record's path under ``root`` (``<root>/<name>-<date>-<time>.json``): a command that writes a
    record by default never overwrites one, tracked or not."""
    return Path(root) / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}.json"


def write_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` (its folder made if missing) through a temporary file in the same folder
    and ``os.replace``: a grid killed mid-write leaves the old file or the new one, never half of one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    temporary.write_text(text)
    os.replace(temporary, path)
