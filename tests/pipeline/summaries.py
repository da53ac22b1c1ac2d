"""What two runs of a grid must agree on: a summary's numbers, without what measures the run itself."""

_UNMEASURED = ("wall_time", "finished_at", "machine", "commands", "seconds", "_s")


def numbers(value):
    """``value`` (a summary) without the times, the machine and the commands, at any depth."""
    if isinstance(value, dict):
        return {
            k: numbers(v)
            for k, v in value.items()
            if not any(k.startswith(u) or k.endswith(u) for u in _UNMEASURED)
        }
    if isinstance(value, list):
        return [numbers(v) for v in value]
    return value
