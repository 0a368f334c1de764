"""The agent's grids from gymnasium spaces: representative states over a ``Box`` of observations,
representative actions over a ``Box`` of actions or a ``Discrete`` space's own set, with errors
that name the argument a user passed and say how to mend it."""
from __future__ import annotations

from typing import Any, Literal, Tuple

import numpy as np
from gymnasium import spaces

from cvq import _core
from cvq.actions import ActionSet, discrete_space_action_set, is_discrete_space
from cvq.data import box_bounds

__all__ = ["Interpolation", "MAX_STATE_AXES", "action_set", "observation_grid", "spaces_of"]

#: the state grid's interpolations (multilinear: eq. 2-3, the paper's)
Interpolation = Literal["multilinear", "simplex"]
#: the most axes a state grid takes (the core's limit, ``MAX_AXES`` in src/learning/simplex.rs)
MAX_STATE_AXES = 16


def spaces_of(first: Any, action_space: Any) -> Tuple[Any, Any]:
    """``(observation_space, action_space)`` from an env or vector env passed first, or the two
    spaces as given."""
    if hasattr(first, "single_observation_space"):
        spaces = (first.single_observation_space, first.single_action_space)
    elif hasattr(first, "observation_space") and hasattr(first, "action_space"):
        spaces = (first.observation_space, first.action_space)
    else:
        return first, action_space
    if action_space is not None:
        raise TypeError("Agent: pass an env, or its observation_space and action_space, not an env "
                        "and an action_space")
    return spaces


def _axes(bad: np.ndarray) -> str:
    """``"axis 1 is"``, ``"axes 1 and 3 are"``, ``"axes 0, 1 and 3 are"``."""
    names = [str(int(k)) for k in bad]
    if len(names) == 1:
        return f"axis {names[0]} is"
    return f"axes {', '.join(names[:-1])} and {names[-1]} are"


def _check_bounded(what: str, lo: np.ndarray, hi: np.ndarray) -> None:
    """A grid needs a finite box: name the unbounded axes and say how to bound them."""
    bad = np.flatnonzero(~(np.isfinite(lo) & np.isfinite(hi)))
    if bad.size:
        raise ValueError(
            f"{what} {_axes(bad)} unbounded (low {lo.tolist()}, high {hi.tolist()}); a grid needs "
            f"finite bounds: pass {what}_low=[...] and {what}_high=[...] to cvq.Agent, one value per "
            f"axis (e.g. the range the task visits); inputs outside them are clamped to the box.")


def _check_not_an_image(space: Any) -> None:
    """A grid has one axis per observation value, at most :data:`MAX_STATE_AXES`: an image (or a
    flattened one) is refused here, with the way out, before any other check speaks of axes."""
    size = int(np.prod(getattr(space, "shape", None) or (0,)))
    if isinstance(space, spaces.Box) and size > MAX_STATE_AXES:
        raise ValueError(
            f"observation: {size} values per observation (shape {space.shape}) cannot be the axes of a "
            f"grid of representative states (at most {MAX_STATE_AXES}); an image needs a feature "
            f"extractor that turns it into a few values first, such as cvq/BallChase-v0's "
            f"observation='centroid' (the ball's centroid in the image, 2 values)")


def _grid(space: Any, low: Any, high: Any, num: Any, what: str, num_name: str,
          interpolation: Interpolation = "multilinear") -> _core.Grid:
    """A grid over a space's box; the core checks the numbers, this adds which argument."""
    if what == "observation":
        _check_not_an_image(space)
    lo, hi = box_bounds(space, what, low, high)
    try:
        return _core.Grid(lo, hi, num, interpolation=interpolation)
    except _core.ArgumentError as e:
        reason = str(e).split(": ", 1)[-1]
        if e.arg == "num":
            raise ValueError(f"{num_name}: {reason}") from None
        if e.arg == "interpolation":
            raise ValueError(f"interpolation: {reason}") from None
        _check_bounded(what, lo, hi)
        raise ValueError(f"{what}: {e}") from None


def action_set(space: Any, low: Any, high: Any, num: Any) -> ActionSet:
    """The agent's actions: a Discrete space's own set (``Grid.discrete(n)``, nothing to choose),
    else a grid of ``num`` points per axis over the Box (5 by default, the paper's)."""
    if is_discrete_space(space):
        given = [name for name, v in (("action_num", num), ("action_low", low), ("action_high", high))
                 if v is not None]
        if given:
            raise ValueError(f"{given[0]}: the action space {space!r} is a discrete set of actions, "
                             f"used as it is (cvq.Grid.discrete({int(space.n)})); do not pass "
                             f"{' or '.join(given)}")
        return ActionSet(*discrete_space_action_set(space))
    if space is not None and not isinstance(space, spaces.Box):
        raise ValueError(f"action: cvq takes a 1-D gymnasium Box (continuous values) or a Discrete "
                         f"action space, got {type(space).__name__}: {space!r}")
    return ActionSet(_grid(space, low, high, 5 if num is None else num, "action", "action_num"))


def observation_grid(space: Any, low: Any, high: Any, num: Any,
               interpolation: Interpolation = "multilinear") -> _core.Grid:
    """The representative states over an observation ``Box`` (``state_num`` points per axis)."""
    return _grid(space, low, high, num, "observation", "state_num", interpolation)
