"""Reading a run's TensorBoard events back, for tests."""

from pathlib import Path

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator


def scalars(run_dir: Path, key: str) -> list[tuple[int, float]]:
    """(step, value) of one scalar key in ``run_dir/tensorboard``."""
    events = EventAccumulator(str(run_dir / "tensorboard"))
    events.Reload()
    return [(e.step, e.value) for e in events.Scalars(key)]
