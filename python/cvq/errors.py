"""The library's error for a rejected argument, raised from Python code as the core raises it,
and the checks of one step's numbers that raise it."""
from __future__ import annotations

from typing import Any

import numpy as np

from cvq import _core

__all__ = ["argument_error", "count", "finite_row", "finite_number"]


def argument_error(arg: str, message: str) -> _core.ArgumentError:
    """A :class:`cvq.ArgumentError` (a ValueError) for ``arg``: the message starts with the
    argument's name, and ``arg`` holds it, as the core's own errors do."""
    err = _core.ArgumentError(f"{arg}: {message}")
    err.arg = arg
    return err


def finite_row(value: Any, n: int, arg: str) -> np.ndarray:
    """``value`` as a float64 row of ``n`` finite numbers (shape ``(n,)``, or a scalar when
    ``n == 1``). TypeError naming ``arg`` for a value that is not numeric; ArgumentError for
    another shape or a NaN or infinite entry."""
    arr = np.asarray(value)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise TypeError(f"{arg}: must be numeric, got {type(value).__name__} of dtype {arr.dtype}")
    if not (arr.shape == (n,) or (arr.shape == () and n == 1)):
        raise argument_error(arg, f"has shape {arr.shape}; expected ({n},)")
    row = arr.astype(np.float64).reshape(n)
    if not np.isfinite(row).all():
        raise argument_error(arg, f"is not finite (NaN or inf): {row.tolist()}")
    return row


def finite_number(value: Any, arg: str) -> float:
    """``value`` as a finite float (a number or a 0-d / 1-element array); TypeError naming ``arg``
    for a value that is not a number, ArgumentError for more than one value, NaN or inf."""
    arr = np.asarray(value)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise TypeError(f"{arg}: must be a number, got {type(value).__name__} {value!r}")
    if arr.size != 1:
        raise argument_error(arg, f"must be one number, got shape {arr.shape}")
    number = float(arr.reshape(-1)[0])
    if not np.isfinite(number):
        raise argument_error(arg, f"must be a finite number, got {number!r}")
    return number


def count(value: Any, arg: str, minimum: int = 1, where: str = "") -> int:
    """``value`` as an int of at least ``minimum``: TypeError for anything else (bools too),
    ArgumentError (``.arg`` is ``arg``) below ``minimum``; the messages start with ``where``
    (default ``arg``)."""
    label = where or arg
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{label} must be an int, got {type(value).__name__} {value!r}")
    if value < minimum:
        err = _core.ArgumentError(f"{label} must be >= {minimum}, got {value}")
        err.arg = arg
        raise err
    return int(value)
