"""An agent's actions between the env and the learner: a Box's continuous commands, or the
actions of a gymnasium ``Discrete(n, start)`` space as the indices of a discrete action set.

Inside the library (the learner, the time to update's held action, the rollout) an action is a
float64 row of ``m`` values: a continuous command for a Box, the index ``0 .. n-1`` of
:meth:`cvq.Grid.discrete` (``m = 1``) for a Discrete space. :class:`ActionSet` is the one place
that turns them into the env's actions and back (``index + start``, int64), draws random ones,
and checks an env's action space against the agent's.
"""
from __future__ import annotations

from typing import Any, Optional, Tuple

import numpy as np
from gymnasium import spaces

from cvq import _core
from cvq.errors import argument_error, finite_row
from cvq.replay import arrays

__all__ = ["ActionSet", "is_discrete_space", "discrete_space_action_set"]


def is_discrete_space(space: Any) -> bool:
    """Whether ``space`` is a gymnasium ``Discrete`` space."""
    return isinstance(space, spaces.Discrete)


def discrete_space_action_set(space: Any) -> Tuple[_core.Grid, int]:
    """The action set of a ``Discrete(n, start)`` space: ``(Grid.discrete(n), start)``."""
    return _core.Grid.discrete(int(space.n)), int(space.start)


class ActionSet:
    """The action grid of an agent with the env's view of it.

    ``grid``: the learner's action grid; ``start``: the first action of a Discrete space (the
    env's action is ``index + start``; 0 for a Box).
    """

    def __init__(self, grid: _core.Grid, start: int = 0) -> None:
        self.grid = grid
        self.discrete = bool(grid.is_discrete)
        self.start = int(start)

    def __repr__(self) -> str:
        if not self.discrete:
            return f"action_num={list(self.grid.shape)}"
        start = f", start={self.start}" if self.start else ""
        return f"action_space=Discrete({len(self.grid)}{start})"

    def random(self, rng: np.random.Generator, size: Optional[int] = None) -> np.ndarray:
        """Uniformly random actions (the paper explores at random): ``(m,)`` for ``size=None``,
        else ``(size, m)``; on a discrete set integer draws ``rng.integers(n)``."""
        g = self.grid
        shape = (g.ndim,) if size is None else (size, g.ndim)
        if self.discrete:
            return rng.integers(len(g), size=shape).astype(np.float64)
        return rng.uniform(g.low, g.high, shape)

    def to_env(self, actions: np.ndarray, dtype: Any) -> np.ndarray:
        """A ``(B, m)`` batch of the library's actions as the env's: a Box's clipped to its box
        in ``dtype``, ``(B, m)``; a Discrete space's as int64 ``index + start``, ``(B,)``."""
        actions = np.asarray(actions, dtype=np.float64)
        if self.discrete:
            return np.rint(actions[:, 0]).astype(np.int64) + self.start
        lo, hi = np.asarray(self.grid.low), np.asarray(self.grid.high)
        return np.clip(actions, lo, hi).astype(dtype)

    def one_to_env(self, action: np.ndarray, dtype: Any) -> np.ndarray:
        """One action ``(m,)`` as the env's: a Box's in ``dtype`` (as given, not clipped), a
        Discrete space's as a 0-d int64 array (what ``Discrete.contains`` accepts)."""
        if self.discrete:
            return np.asarray(int(np.rint(action[0])) + self.start, dtype=np.int64)
        return action.astype(dtype)

    def from_env(self, action: Any, arg: str = "action") -> np.ndarray:
        """One env action as the library's ``(m,)`` float64 row, checked (:class:`cvq.ArgumentError`
        naming ``arg``): a Discrete space's (an int, a 0-d or a 1-element array) as its index, a
        Box's as ``m`` finite numbers (outside the box is allowed: the grid clamps it)."""
        if not self.discrete:
            return finite_row(action, int(self.grid.ndim), arg)
        arr = np.asarray(action)
        n = len(self.grid)
        ok = arr.size == 1 and (np.issubdtype(arr.dtype, np.integer) or (
            np.issubdtype(arr.dtype, np.floating) and float(arr.reshape(-1)[0]).is_integer()))
        index = int(arr.reshape(-1)[0]) - self.start if ok else -1
        if not 0 <= index < n:
            raise argument_error(arg, f"expected one action of Discrete({n}"
                                      f"{f', start={self.start}' if self.start else ''}), a whole number in "
                                      f"[{self.start}, {self.start + n}), got {action!r}")
        return np.array([float(index)])

    def learner_data(self, data: Any) -> Any:
        """A data set whose actions are the env's (``Dataset``, or the tuple of arrays) with
        the learner's indices: unchanged unless the Discrete space starts elsewhere than 0."""
        if not self.discrete or self.start == 0:
            return data
        X, U, R, XN, T = arrays(data, "fit: data")
        return X, np.asarray(U, dtype=np.float64) - self.start, R, XN, T

    def check_space(self, space: Any, where: str) -> None:
        """``space`` must be of the kind of these actions: a Discrete of the same size and start
        for a discrete set (see :meth:`check_env_space`), anything but a Discrete for a grid."""
        if self.discrete:
            self.check_env_space(space, None, where)
        elif is_discrete_space(space):
            raise TypeError(f"{where}: {space!r} is a Discrete space, but the agent's actions are a "
                            f"grid over a Box ({self!r})")

    def check_env_space(self, space: Any, mine: Any, where: str) -> None:
        """For a Discrete set: the env's action space must be a ``Discrete`` of the same ``n``
        and ``start`` (TypeError for another kind, ValueError for another size)."""
        n = len(self.grid)
        if not is_discrete_space(space):
            raise TypeError(f"{where}: the action space must be a gymnasium Discrete({n}) like the "
                            f"agent's, got {space!r}")
        if int(space.n) != n or int(space.start) != self.start:
            raise ValueError(f"{where}: the action space {space!r} does not match the agent's "
                             f"{mine if mine is not None else self}")
