"""A command-line entry point refusing bad input: exit status 2 and one line on stderr."""

from collections.abc import Callable, Sequence

import pytest


def refused(main: Callable[[Sequence[str]], None], args: Sequence[str], capsys: pytest.CaptureFixture) -> str:
    """Run ``main(args)``, expecting it to refuse them; the one line it wrote."""
    with pytest.raises(SystemExit) as exit_:
        main(args)
    error = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and len(error.splitlines()) == 1, error
    return error
