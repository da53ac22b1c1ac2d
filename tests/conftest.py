"""The suite's order, for `make test` on every core (pytest-xdist's load scheduler, `-n auto --dist
load --maxschedchunk 1`). That scheduler hands each worker two tests from the front of the list, then
one at a time as they end. So the long tests (marked `slow(minutes=...)`, longest first, then the other
slow ones) go to the even places, each paired with a fast test: every worker starts on a long test, and
no long test is left to start when the others are nearly done."""

import pytest


def expected_minutes(item: pytest.Item) -> float:
    """The minutes a test's `slow` marker states (on the 2-core development machine): 0 for a slow test
    that states none, -1 for a fast one."""
    slow = item.get_closest_marker("slow")
    return -1.0 if slow is None else float(slow.kwargs.get("minutes", 0.0))


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    long = sorted((i for i in items if expected_minutes(i) >= 0), key=expected_minutes, reverse=True)
    fast = [i for i in items if expected_minutes(i) < 0]
    paired = [test for pair in zip(long, fast, strict=False) for test in pair]
    items[:] = paired + long[len(paired) // 2 :] + fast[len(paired) // 2 :]
