"""The suite's order: longest first. `make test` runs on every core (pytest-xdist's `-n auto`, the
work-stealing scheduler), which hands each worker a contiguous share of the collected tests; a
15-minute test collected last would start when the other worker has nothing left to do and run alone.
So tests marked `slow(minutes=...)` start first, longest first, then the other slow tests, then the
rest in collection order (the sort is stable)."""

import pytest


def expected_minutes(item: pytest.Item) -> float:
    """The minutes a test's `slow` marker states (on the 2-core development machine), 0 if none."""
    slow = item.get_closest_marker("slow")
    return -1.0 if slow is None else float(slow.kwargs.get("minutes", 0.0))


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    items.sort(key=expected_minutes, reverse=True)
