"""Atomic checkpoint files, loaded with ``weights_only=True`` and checked before anything is restored."""

from __future__ import annotations

import os
import pickle
import struct
import tempfile
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

FORMAT_VERSION = 1


def save(path: str | Path, payload: Mapping[str, Any]) -> None:
    """Write ``payload`` to ``path`` atomically: a temporary file in the same folder, then ``os.replace``.

    A run killed while saving leaves the previous checkpoint intact. NumPy arrays become tensors so
    that the file loads with ``weights_only=True``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as file:
            torch.save({"format_version": FORMAT_VERSION, **_to_torch(payload)}, file)
            file.flush()
            os.fsync(file.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def load(path: str | Path, required: tuple[str, ...] = ()) -> dict[str, Any]:
    """Load a checkpoint with ``weights_only=True``; a missing, corrupt or foreign file fails in one line."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint {path} does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except (
        RuntimeError,
        EOFError,
        pickle.UnpicklingError,
        zipfile.BadZipFile,
        OSError,
        ValueError,
        struct.error,
    ) as error:  # whatever a file that is no checkpoint makes torch.load raise
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise ValueError(
            f"checkpoint {path} is corrupt or not a dqn_btom checkpoint ({reason[:200]})"
        ) from None
    if not isinstance(payload, dict) or payload.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"checkpoint {path} is not a dqn_btom checkpoint of format {FORMAT_VERSION}")
    missing = [key for key in required if key not in payload]
    if missing:
        raise ValueError(f"checkpoint {path} lacks {', '.join(missing)}")
    return _to_numpy(payload)


# Keys whose tensors were NumPy arrays when saved (the replay buffer's storage).
_NUMPY_MARK = "__numpy__"


def _to_torch(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return {_NUMPY_MARK: torch.from_numpy(np.ascontiguousarray(value))}
    if isinstance(value, Mapping):
        return {key: _to_torch(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(_to_torch(item) for item in value)
    return value


def _to_numpy(value: Any) -> Any:
    if isinstance(value, dict):
        if set(value) == {_NUMPY_MARK}:
            return value[_NUMPY_MARK].numpy()
        return {key: _to_numpy(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_to_numpy(item) for item in value]
    return value
