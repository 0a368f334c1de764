"""A goal region replayed as one representative state: experiences that start inside it are
attributed to the goal's representative state, so that the region's reward reaches no other
representative state through the contribution values of eq. (9).

On a task whose reward is paid anywhere inside a goal disc (BallChase: within the goal
tolerance of the image's goal point), an experience that starts inside the disc spreads its
update over the vertices of its cell (eq. 2-3, 9), the vertex beside the goal among them: that
vertex averages the disc's reward into its own row and may learn to stop outside the disc.
Replaying those experiences from the goal itself gives their whole contribution to the goal's
vertex (eq. 3: a vertex contributes exactly one at itself). Their next states, actions and
rewards are kept. Why and how it was chosen: ``docs/research/goal-resolution.md``.

Example::

    from cvq import goal

    agent.fit(goal.attribute_to_goal(data, center=(128, 110), radius=10))
"""
from __future__ import annotations

from typing import Any, Tuple

import numpy as np

from cvq.errors import argument_error, finite_number, finite_row
from cvq.replay import arrays

__all__ = ["attribute_to_goal", "inside"]


def inside(states: Any, center: Any, radius: float) -> np.ndarray:
    """Which rows of ``states`` (``(K, n)``) lie within ``radius`` (Euclidean) of ``center``."""
    X = np.asarray(states, dtype=np.float64)
    return np.linalg.norm(X - np.asarray(center, dtype=np.float64), axis=1) <= radius


def attribute_to_goal(data: Any, center: Any, radius: Any) -> Tuple[np.ndarray, ...]:
    """``(X, U, R, X_next, terminal)`` of ``data`` (a :class:`cvq.data.Dataset` or such a tuple)
    with every start state within ``radius`` of ``center`` replaced by ``center``; the data set
    itself is not changed.

    Raises:
        TypeError: ``center`` or ``radius`` is not numeric.
        ValueError (:class:`cvq.ArgumentError`): ``center`` not one finite number per state
            axis, or ``radius`` not a positive finite number.
    """
    X, U, R, XN, T = arrays(data)
    X = np.array(X, dtype=np.float64)
    c = finite_row(center, X.shape[1] if X.ndim == 2 else 1, "center")
    r = finite_number(radius, "radius")
    if not r > 0:
        raise argument_error("radius", f"must be positive, got {r!r}")
    X[inside(X, c, r)] = c
    return X, U, R, XN, T
