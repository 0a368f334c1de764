"""A bound for the loops of the tests: a loop that waits for something fails on reaching its
bound instead of hanging."""
from __future__ import annotations

from collections.abc import Iterator

import pytest


def bounded(limit: int, what: str) -> Iterator[int]:
    """``range(limit)`` that fails the test, naming ``what``, if the loop over it runs out:
    the loop must ``break`` when what it waits for happens."""
    yield from range(limit)
    pytest.fail(f"{what}: not reached within {limit} iterations")
