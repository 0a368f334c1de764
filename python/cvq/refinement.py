"""Refining the state space where the optimal action is discontinuous (the authors' follow-ups).

Takeda, Nakamura, Imai, Ogasawara and Asada, "Enhanced continuous valued Q-learning for real
autonomous robots" (Advanced Robotics, 2000), and "Continuous valued Q-learning method able to
incrementally refine state space" (IROS 2001): function-approximated Q-learning "potentially
has a discontinuity problem of optimal actions given a state"; estimate where the discontinuity
takes place and refine the state space there. This module is that loop over a bare learner
(:class:`cvq.ContinuousQ` or :class:`cvq.TabularQ`) and a fixed data set; the measure, the
refinement rule and the table transfer are the Rust core's (``cvq._core.discontinuities``,
``refine_grid``, ``transfer_table``; their definitions are in ``src/learning/refine/`` and
``docs/refinement.md``; how the settings below were chosen: ``docs/research/refinement.md``).

Example::

    import cvq
    from cvq import refinement

    learner = cvq.ContinuousQ(cvq.Grid([0, 0], [256, 220], [9, 9]),
                              cvq.Grid([-1, -1], [1, 1], [5, 5]))
    refined, history = refine.refine(learner, data)   # data: a cvq.data.Dataset
    refined.state_grid.shape      # the refined grid, e.g. 16 x 15 on BallChase's data
    history["rounds"][0]          # what the first round found and inserted, and why
    history["sweeps"]             # replay sweeps of each fit

``refine`` returns a new learner on the refined grid; the learner passed in is not changed.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Dict, Optional, Tuple, Union

import numpy as np
from numpy.typing import NDArray

from cvq import _core
from cvq.errors import argument_error, finite_row
from cvq.replay import arrays as _arrays, fit_until_stable

__all__ = ["THRESHOLD", "MIN_EXPERIENCES", "ROUNDS", "VERTEX_FACTOR", "Discontinuities",
           "discontinuities", "refine_grid", "refine_around", "transfer", "fit_until_stable", "refine",
           "cell_counts"]

THRESHOLD = 0.25
"""Greedy-action distance (in [0, 1]) from which an edge counts as discontinuous. With the
paper's 5 x 5 representative actions over [-1, 1]^2, 0.25 is one step on both wheels (or two
on one wheel): neighbours that merely differ by one step on one wheel (0.18) do not count."""
MIN_EXPERIENCES = 8
"""The least number of start states a cell the refinement makes must hold."""
ROUNDS = 2
"""Rounds of measure, refine, refit."""
VERTEX_FACTOR = 4
"""Without ``max_vertices``, the refined grid keeps at most this many times the vertices of
the grid it started from."""

Data = Union[Any, Tuple[Any, Any, Any, Any, Any]]


def _states(data: Any) -> np.ndarray:
    """The start states of a data set, or an array of states given as such."""
    if hasattr(data, "arrays") or (isinstance(data, tuple) and len(data) == 5):
        data = _arrays(data)[0]
    return np.asarray(data, dtype=np.float64)


def _actions(learner: Any) -> np.ndarray:
    """The representative actions the core measures distances between. A discrete set's
    indices are no positions (action 2 is no nearer to 1 than to 0), so its actions go in as
    one-hot vectors: any two different ones are equally far apart."""
    grid = learner.action_grid
    if grid.is_discrete:
        return np.eye(len(grid))
    return np.asarray(grid.vertices, dtype=np.float64).reshape(len(grid), grid.ndim)


def _distance_unit(learner: Any) -> float:
    """The core's distance between two different actions of a discrete set of ``k`` as one-hot
    vectors (sqrt(2 / k)), by which distances are divided so that it reads 1; 1 for a grid."""
    grid = learner.action_grid
    return float(np.sqrt(2.0 / len(grid))) if grid.is_discrete and len(grid) > 1 else 1.0


def _core_threshold(learner: Any, threshold: Any) -> Any:
    """``threshold`` in the core's units (see :func:`_distance_unit`); what the core refuses
    (a negative, NaN or non-numeric threshold) is passed on as given, for its message."""
    unit = _distance_unit(learner)
    if unit == 1.0 or not isinstance(threshold, (int, float, np.number)) or not threshold >= 0:
        return threshold
    return float(threshold) * unit


def _max_vertices(learner: Any, max_vertices: Optional[int]) -> int:
    return VERTEX_FACTOR * len(learner.state_grid) if max_vertices is None else max_vertices


@dataclass(frozen=True)
class Discontinuities:
    """The discontinuity measure of a learned table (``cvq._core.discontinuities``).

    Per representative state (``N``): ``best``, its greedy representative action, and
    ``gap``, its best minus its second-best Q (how decided it is). Per edge (a pair of
    neighbouring representative states, one step apart on ``axis``): ``lower``/``upper``
    (flat vertex indices), ``distance`` between their greedy actions in [0, 1] and
    ``crossing``, where along the edge the greedy choice switches (0 at ``lower``). On a
    discrete action set ``distance`` is 1 between any two different actions (and 0 between
    equal ones), so every threshold in (0, 1] counts every change of action.
    """

    best: NDArray[np.int64]
    gap: NDArray[np.float64]
    axis: NDArray[np.int64]
    lower: NDArray[np.int64]
    upper: NDArray[np.int64]
    distance: NDArray[np.float64]
    crossing: NDArray[np.float64]

    def discontinuous(self, threshold: float = THRESHOLD) -> NDArray[np.bool_]:
        """Which edges count as discontinuous at ``threshold`` (their actions differ by it)."""
        return (self.distance >= threshold) & (self.distance > 0)


def discontinuities(learner: Any) -> Discontinuities:
    """The discontinuity measure of ``learner``'s table on its representative states."""
    d = _core.discontinuities(learner.state_grid, learner.q, _actions(learner))
    d["distance"] = d["distance"] / _distance_unit(learner)
    return Discontinuities(**d)


def refine_grid(learner: Any, data: Any, *, threshold: float = THRESHOLD,
                min_experiences: int = MIN_EXPERIENCES,
                max_vertices: Optional[int] = None) -> Tuple[Any, Dict[str, Any]]:
    """One round of refinement of ``learner``'s state grid where its table is discontinuous.

    ``data``: a :class:`cvq.data.Dataset`, a tuple ``(X, U, R, X_next, terminal)`` or the
    start states ``X`` themselves, shape ``(K, n)``. Returns the refined grid (the same grid
    when nothing qualifies) and the report of ``cvq._core.refine_grid`` (inserted breakpoints
    and their causes, discontinuous edges and spikes found). ``max_vertices`` defaults to
    ``VERTEX_FACTOR`` times the grid's vertices. On a discrete action set any two different
    greedy actions are 1 apart (see :class:`Discontinuities`).
    """
    return _core.refine_grid(learner.state_grid, learner.q, _actions(learner), _states(data),
                             _core_threshold(learner, threshold), min_experiences,
                             _max_vertices(learner, max_vertices))


def refine_around(state_grid: _core.Grid, center: Any, half_width: Any) -> _core.Grid:
    """``state_grid`` with breakpoints added at ``center - half_width`` and ``center + half_width``
    on every axis: a box of representative states around ``center`` (a goal), fixed before
    learning, so that experiences inside the box share no representative state with the
    vertices outside it (eq. 2-3 take the cell's own width as unit length, footnote 1).

    ``center``: ``n`` finite numbers; ``half_width``: one positive number for every axis or
    ``n`` of them (e.g. a goal tolerance). A breakpoint that the grid has already is kept once.
    The grid stays a tensor product (``Grid.from_points``, its interpolation kept), so the box's
    breakpoints cross the whole state space. Returns the new grid.

    Raises:
        TypeError: ``center`` or ``half_width`` is not numeric.
        ValueError (:class:`cvq.ArgumentError`): ``center`` not ``n`` finite numbers, a
            ``half_width`` that is not positive and finite, or a breakpoint outside the open
            box of the grid (between its first and last breakpoint of that axis).
    """
    if getattr(state_grid, "is_discrete", False):
        raise argument_error("state_grid", "a discrete set of actions has no breakpoints to add")
    n = int(state_grid.ndim)
    c = finite_row(center, n, "center")
    h = np.asarray(half_width)
    h = finite_row(np.broadcast_to(h, (n,)) if h.ndim == 0 else h, n, "half_width")
    if not (h > 0).all():
        raise argument_error("half_width", f"must be positive on every axis, got {h.tolist()}")
    points = []
    for k, axis in enumerate(state_grid.points):
        lo, hi = float(axis[0]), float(axis[-1])
        new = [c[k] - h[k], c[k] + h[k]]
        if not all(lo < p < hi for p in new):
            raise argument_error("half_width", f"the box {new[0]:g} .. {new[1]:g} around center {c[k]:g} "
                                 f"on axis {k} must lie inside the grid's {lo:g} .. {hi:g}")
        same = [p for p in new if np.isclose(axis, p, rtol=0.0, atol=1e-9 * (hi - lo)).any()]
        points.append(np.union1d(axis, [p for p in new if p not in same]))
    return _core.Grid.from_points(points, interpolation=state_grid.interpolation)


def transfer(learner: Any, state_grid: Any) -> Any:
    """A new learner of ``learner``'s class on ``state_grid``, same representative actions,
    alpha and gamma, whose table is ``learner``'s carried over by eq. (5) (exact on the
    vertices both grids share), so that learning continues rather than restarts."""
    table = _core.transfer_table(learner.state_grid, learner.q, state_grid)
    new = type(learner)(state_grid, learner.action_grid, alpha=learner.alpha, gamma=learner.gamma)
    new.q = table
    return new


def refine(learner: Any, data: Data, *, rounds: int = ROUNDS, threshold: float = THRESHOLD,
           min_experiences: int = MIN_EXPERIENCES, max_vertices: Optional[int] = None,
           max_sweeps: int = 300, patience: int = 5, shuffle: Optional[int] = None,
           progress: bool = False) -> Tuple[Any, Dict[str, Any]]:
    """Fit, measure, refine, refit on the same data set until no cell qualifies or the budget
    is spent; return the refined learner and the history.

    Round 0 fits a copy of ``learner`` (:func:`fit_until_stable` with ``max_sweeps``,
    ``patience`` and ``shuffle``). Each of up to ``rounds`` rounds then measures the table
    (:func:`discontinuities`), refines the grid (:func:`refine_grid` with ``threshold``,
    ``min_experiences`` and ``max_vertices``), carries the table over (:func:`transfer`) and
    refits on the same data. It stops early when a round inserts nothing: no discontinuity, or
    none that the data support within the vertex budget. ``learner`` itself is not changed.

    The history: ``grids`` (the grid fitted in each round, the first being ``learner``'s),
    ``rounds`` (per refinement round: ``discontinuous_edges``, ``spikes``, ``insertions``,
    ``vertices`` after it), ``sweeps`` and ``converged`` (per fit), ``fits`` (each fit's
    :func:`~cvq.replay.fit_until_stable` history), ``stopped`` (why).

    Raises:
        ValueError: ``rounds < 0``, or what :func:`refine_grid` rejects (a negative or NaN
            ``threshold``, ``min_experiences < 1``, an empty data set or one of another
            dimension), before anything is fitted.
    """
    if isinstance(rounds, bool) or not isinstance(rounds, (int, np.integer)) or rounds < 0:
        raise ValueError(f"rounds: expected a whole number >= 0, got {rounds!r}")
    data = _arrays(data)  # a Dataset, or any sequence of the five arrays
    X = np.asarray(data[0], dtype=np.float64)
    budget = _max_vertices(learner, max_vertices)
    _core.check_refinement(learner.state_grid, X, threshold, min_experiences, budget)
    fit = functools.partial(fit_until_stable, max_sweeps=max_sweeps, patience=patience, shuffle=shuffle,
                            progress=progress)
    current = transfer(learner, learner.state_grid)
    fits = [fit(current, data, desc="fit round 0")]
    history: Dict[str, Any] = {"grids": [current.state_grid], "rounds": [], "stopped": "rounds spent"}
    for r in range(rounds):
        grid, report = refine_grid(current, X, threshold=threshold, min_experiences=min_experiences,
                                   max_vertices=budget)
        report["vertices"] = len(grid)
        history["rounds"].append(report)
        if not report["insertions"]:
            history["stopped"] = ("no discontinuity" if report["discontinuous_edges"] == 0 else
                                  "no discontinuity the data support within the vertex budget")
            break
        current = transfer(current, grid)
        fits.append(fit(current, data, desc=f"fit round {r + 1}"))
        history["grids"].append(grid)
    history["sweeps"] = [f["sweeps"] for f in fits]
    history["converged"] = [f["converged"] for f in fits]
    history["fits"] = fits
    return current, history


def cell_counts(state_grid: Any, data: Any) -> NDArray[np.int64]:
    """How many of the data's start states each cell of ``state_grid`` holds (the support
    :func:`refine_grid` tests), shaped like the grid's cells."""
    return _core.cell_counts(state_grid, _states(data))
