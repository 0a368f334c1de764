"""The library's error for a rejected argument, raised from Python code as the core raises it."""
from __future__ import annotations

from cvq import _core

__all__ = ["argument_error"]


def argument_error(arg: str, message: str) -> _core.ArgumentError:
    """A :class:`cvq.ArgumentError` (a ValueError) for ``arg``: the message starts with the
    argument's name, and ``arg`` holds it, as the core's own errors do."""
    err = _core.ArgumentError(f"{arg}: {message}")
    err.arg = arg
    return err
