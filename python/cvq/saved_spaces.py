"""An agent's gymnasium spaces in its file: a ``Box`` or a ``Discrete`` as plain JSON (no pickle),
and back, so that a loaded agent knows its spaces and :meth:`cvq.Agent.load` can check an env's
against them."""
from __future__ import annotations

from typing import Any, Dict, Optional

import numpy as np
from gymnasium import spaces

__all__ = ["describe", "rebuild", "check_same", "check_given"]


def describe(space: Any) -> Optional[Dict[str, Any]]:
    """A Box's bounds, shape and dtype or a Discrete's ``n`` and ``start`` as JSON values; None for
    no space or one of another kind (the agent then knows only its grids)."""
    if isinstance(space, spaces.Box):
        return {"type": "Box", "low": np.asarray(space.low, np.float64).tolist(),
                "high": np.asarray(space.high, np.float64).tolist(), "shape": list(space.shape),
                "dtype": np.dtype(space.dtype).name}
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    return None


def rebuild(described: Optional[Dict[str, Any]]) -> Any:
    """The space :func:`describe` described (None for None); ValueError for a damaged description."""
    if described is None:
        return None
    try:
        if described["type"] == "Box":
            dtype = np.dtype(described["dtype"])
            shape = tuple(int(k) for k in described["shape"])
            low = np.asarray(described["low"], np.float64).reshape(shape).astype(dtype)
            high = np.asarray(described["high"], np.float64).reshape(shape).astype(dtype)
            return spaces.Box(low, high, shape, dtype)
        if described["type"] == "Discrete":
            return spaces.Discrete(int(described["n"]), start=int(described["start"]))
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"a saved space is damaged ({e!r})") from None
    raise ValueError(f"a saved space is of an unknown type {described.get('type')!r}")


def check_same(given: Any, saved: Any, what: str, where: str) -> None:
    """``given`` (an env's space) must be the saved one: same kind, shape, bounds and dtype (a
    Box), or the same ``n`` and ``start`` (a Discrete). TypeError for another kind, ValueError
    for another space of the same kind."""
    if type(given) is not type(saved) and not (isinstance(given, type(saved)) or isinstance(saved, type(given))):
        raise TypeError(f"{where}: the {what} space {given!r} is not of the kind the agent was saved with, {saved!r}")
    if given != saved:
        raise ValueError(f"{where}: the {what} space {given!r} is not the one the agent was saved with, {saved!r}")


def check_given(given: Any, saved: Any, grid: Any, what: str, where: str) -> None:
    """A space given to a loaded agent: the saved one (:func:`check_same`) if one was saved, else
    of as many values as ``grid`` has axes (ValueError). None passes."""
    if given is None:
        return
    if saved is not None:
        check_same(given, saved, what, where)
        return
    n = int(np.prod(getattr(given, "shape", None) or (0,)))
    if n != int(grid.ndim):
        raise ValueError(f"{where}: the {what} space {given!r} has {n} values; the agent's {what} grid "
                         f"has {grid.ndim} axes")
