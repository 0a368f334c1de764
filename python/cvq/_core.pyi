"""Typed interface of ``cvq._core``, the Rust core of cvq.

Continuous Valued Q-learning (Y. Takahashi, M. Takeda and M. Asada, 1999). The classes here
are re-exported from ``cvq``:

* :class:`Grid` -- representative states or actions and their contribution values
  (section 3.1, eq. 2-4);
* :class:`QLearner` -- the common interface of the two learners;
* :class:`ContinuousQ` -- the paper's method (section 3.2, eq. 5-9);
* :class:`TabularQ` -- standard one-step Q-learning on the same grids (eq. 1), the baseline;
* :class:`UpdateTiming` -- the "time to update" of section 3.3;
* :class:`Camera` and :func:`segment_ball` -- the robot's camera (section 4.1), wrapped by
  ``cvq.envs.camera``.

Conventions used in the shapes below: a state grid has ``n`` axes and ``N`` vertices (the
representative states ``s_i``), an action grid ``m`` axes and ``M`` vertices (the
representative actions ``a_j``), and ``B`` is the length of a batch.

Inputs are array-likes (lists, tuples, numpy arrays of any real dtype and memory layout);
they are copied to float64. Every method checks all its input before it changes anything:
a wrong shape or a NaN/infinite value raises ``ValueError`` (the message starts with the
argument's name and gives the expected shape), an input that is not numeric raises
``TypeError``.

Static typing of "one point or a batch": the methods that give a float for one point and an
array for a batch are overloaded. A Python scalar or a flat sequence (``[0.1, 0.2]``) is one
point and types as ``float``; a nested sequence (``[[0.1, 0.2], ...]``) is a batch and types
as an array. A numpy array's number of dimensions is not known statically, so an ndarray
argument gives the union ``float | NDArray[np.float64]``: narrow it with ``float(...)`` or
``np.asarray(...)``.
"""

from collections.abc import Callable, Iterable, Sequence
from typing import Any, ClassVar, Literal, SupportsFloat, SupportsIndex, final, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray
from typing_extensions import Self, TypeAlias, disjoint_base

__version__: str
"""The version of the cvq package the core was built from (``Cargo.toml``)."""

__all__ = [
    "__version__", "ArgumentError", "Grid", "QLearner", "ContinuousQ", "TabularQ", "UpdateTiming", "Memory",
    "OnlineRun", "Camera", "segment_ball", "segment_window", "ball_in_robot_frame", "ground_point", "planar_to_world",
]

_Point: TypeAlias = float | Sequence[float]
"""One point statically known as such: a scalar (for a 1-axis grid) or a flat sequence."""

_Batch: TypeAlias = Sequence[Sequence[float]]
"""A batch of points statically known as such: a sequence of flat sequences."""

_Flag: TypeAlias = bool | np.bool_
"""A single terminal flag: a Python ``bool`` or a numpy bool (an ``int`` raises TypeError)."""


class ArgumentError(ValueError):
    """A rejected argument: the message starts with the argument's name and says what was
    wrong; ``arg`` is that name (e.g. ``"num"``, ``"x"``, ``"timeout"``).

    Every check of the core raises it, so ``except ValueError`` catches it, and code that
    wraps the core can tell which argument was refused without reading the message.
    """

    arg: str

@final
class Grid:
    """Representative states (or actions): the vertices of a grid over a box.

    Section 3.1 of the paper: the ``n``-dimensional space is tessellated into hyper cubes
    whose vertices are the representative vectors ``x^i`` (``i = 1 .. N``). An input ``x``
    is described by its contribution vector ``w^x = (w_1^x, ..., w_N^x)`` (eq. 2-3): only the
    ``2^n`` vertices of the hyper cube holding ``x`` contribute, each with the volume of the
    hyper box diagonal to it; the values are non-negative and sum to one (eq. 4).

    ``Grid(low, high, num)`` places ``num[k] >= 2`` evenly spaced values from ``low[k]`` to
    ``high[k]`` (both included) on axis ``k``; :meth:`from_points` takes explicit, strictly
    increasing breakpoints per axis, and the contribution values then use each cell's own
    width as the unit length (footnote 1 of the paper: "the unit length is determined by
    normalizing the length of each axis appropriately").

    Vertices are numbered in numpy C order (the last axis varies fastest), so vertex ``i``
    is ``grid.vertices[i]`` and the table ``Q_ij`` of a learner is indexed by these numbers.
    Inputs outside the box are clamped to its boundary. A grid is immutable, hashable,
    compares equal to a grid with the same breakpoints, and pickles. Its ``repr`` prints
    every value with 6 significant digits (``"%.6g"``), for reading only: a grid built from
    float32 ``-1.2`` keeps the float64 ``-1.2000000476837158`` it was given and prints
    ``-1.2``.

    Example::

        >>> import cvq
        >>> states = cvq.Grid(low=[0, 0], high=[256, 220], num=[9, 9])  # the paper's image
        >>> actions = cvq.Grid([-1, -1], [1, 1], 5)                   # 5 x 5 motor commands
        >>> len(states), states.shape, states.ndim
        (81, (9, 9), 2)
        >>> idx, w = states.weights([40.0, 30.0])                      # 2^n = 4 vertices
        >>> float(w.sum())
        1.0

    ``interpolation="simplex"`` replaces the 2^n contributions of the hyper cube by the
    ``n + 1`` of the simplex holding ``x`` in the Kuhn (Freudenthal) triangulation of each
    cube: with ``f`` the local coordinates of ``x`` in its cell and the axes sorted by ``f``
    descending (p1, ..., pn), the vertices are the cell's lower corner and then one step up
    along p1, p2, ...; the weights are ``1 - f_p1, f_p1 - f_p2, ..., f_pn``. They are
    non-negative, sum to one (eq. 4), are exact at vertices, reproduce ``x`` (linear
    precision) and are continuous; a query costs O(n log n) instead of O(2^n). Multilinear
    is the paper's and the default.

    A discrete action set (a gymnasium ``Discrete(n)``) is :meth:`discrete`.

    Args:
        low: lower corner of the box, shape ``(n,)`` (a scalar makes a 1-axis grid).
        high: upper corner of the box, shape ``(n,)``; ``high[k] > low[k]``.
        num: points per axis, an int for every axis or ``n`` ints, each a whole number >= 2.
        interpolation: ``"multilinear"`` (eq. 2-3, the paper's) or ``"simplex"``.

    Raises:
        TypeError: ``low``, ``high`` or ``num`` is not numeric.
        ValueError: ``low``/``high`` are not 1-D or differ in length, a bound is not finite,
            ``low[k] >= high[k]``, ``num`` has the wrong length or a value that is not a whole
            number >= 2, the grid would have more than 2**40 vertices, or ``interpolation``
            is not one of the two names.
    """

    def __new__(
        cls,
        low: ArrayLike,
        high: ArrayLike,
        num: ArrayLike,
        *,
        interpolation: Literal["multilinear", "simplex"] = "multilinear",
    ) -> Self: ...
    @classmethod
    def from_points(
        cls,
        points: Iterable[ArrayLike],
        *,
        interpolation: Literal["multilinear", "simplex"] = "multilinear",
    ) -> Grid:
        """A grid from explicit breakpoints, one strictly increasing sequence per axis.

        The cell between two neighbouring breakpoints is the unit of length on that axis
        (footnote 1), so a contribution value is linear within each cell.

        Args:
            points: ``n`` sequences (1 <= n <= 16), each of at least 2 finite, strictly
                increasing values. ``points[k]`` are the representative values of axis ``k``.
            interpolation: as for ``Grid(...)``: ``"multilinear"`` or ``"simplex"``.

        Returns:
            A grid with ``len(points[0]) * ... * len(points[n-1])`` vertices;
            ``grid.is_uniform`` is False.

        Raises:
            TypeError: ``points`` is not iterable, or an axis is not numeric.
            ValueError: no axis or more than 16, an axis that is not 1-D, has fewer than 2
                points, is not finite or not strictly increasing, or too many vertices.
        """

    @classmethod
    def discrete(cls, n: SupportsIndex) -> Grid:
        """A discrete set of ``n`` actions, numbered ``0 .. n-1``: the action grid for a
        gymnasium ``Discrete(n)`` space.

        It is a one-axis grid whose representative values are the indices (``points`` is
        ``[0, 1, ..., n-1]``), and an action's contribution vector is one-hot on its index
        (eq. 5 with ``w^u = e_u``). Inputs must be whole numbers in ``[0, n)``; anything else
        is an :class:`ArgumentError` naming the argument (``u`` in the learners). Both
        learners take it as their action grid (see :class:`ContinuousQ` for the greedy
        action); it cannot be a state grid, take an interpolation or be refined.

        Args:
            n: the number of actions, an int >= 1.

        Raises:
            TypeError: ``n`` is not an int.
            ValueError: ``n`` below 1.
        """

    @property
    def interpolation(self) -> str:
        """How inputs become contribution values: ``"multilinear"`` (the paper's, eq. 2-3),
        ``"simplex"`` (Kuhn triangulation), or ``"discrete"`` (one-hot, :meth:`discrete`)."""

    @property
    def is_discrete(self) -> bool:
        """Whether the grid is a discrete action set (:meth:`discrete`)."""

    @property
    def ndim(self) -> int:
        """Number of axes, ``n``."""

    @property
    def shape(self) -> tuple[int, ...]:
        """Points per axis, a tuple of ``n`` ints; their product is ``len(grid) = N``."""

    @property
    def low(self) -> NDArray[np.float64]:
        """The lower corner of the box (the first breakpoint of every axis), shape ``(n,)``."""

    @property
    def high(self) -> NDArray[np.float64]:
        """The upper corner of the box (the last breakpoint of every axis), shape ``(n,)``."""

    @property
    def points(self) -> list[NDArray[np.float64]]:
        """The breakpoints of each axis: a list of ``n`` 1-D float64 arrays (copies)."""

    @property
    def is_uniform(self) -> bool:
        """Whether the grid is evenly spaced (built by ``Grid(low, high, num)``).

        A grid from :meth:`from_points` is never ``uniform``, even if its points are evenly
        spaced; both kinds with the same breakpoints compare equal.
        """

    @property
    def vertices(self) -> NDArray[np.float64]:
        """The representative vectors ``x^i`` (section 3.1), shape ``(N, n)``, row ``i`` is
        vertex ``i`` (C order, last axis fastest)."""

    def __len__(self) -> int:
        """The number of vertices ``N`` (representative states or actions)."""

    def weights(self, x: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """The sparse contribution vector of ``x``, eq. (2)-(3).

        Only the ``2^n`` vertices of the hyper cube holding ``x`` have a non-zero
        contribution ``w_i^x = prod_k l_i(x_k)`` (eq. 2), with ``l_i(x_k) = 1 - |x_k^i - x_k|``
        in units of the cell width (eq. 3). The values are non-negative and sum to one
        (eq. 4). Vertex indices come out increasing; on a cell boundary some values are 0.
        On a simplex grid the ``C = n + 1`` vertices of the Kuhn simplex holding ``x`` (the
        cell's lower corner first, then one step up along each axis in the order of ``x``'s
        local coordinates, descending); on a discrete set ``C = 1``: the index, weight 1.
        Otherwise ``C = 2^n``.

        Args:
            x: one point, shape ``(n,)`` (a scalar if ``n == 1``), or a batch ``(B, n)``.
                Values outside the box are clamped to it.

        Returns:
            ``(indices, values)``: int64 vertex indices and float64 contribution values, both
            of shape ``(C,)`` for one point or ``(B, C)`` for a batch.

        Raises:
            TypeError: ``x`` is not numeric.
            ValueError: ``x`` has the wrong shape or a value that is not finite (on a
                discrete set: not a whole number in ``[0, N)``).
        """

    def dense_weights(self, x: ArrayLike) -> NDArray[np.float64]:
        """The dense contribution vector ``w^x = (w_1^x, ..., w_N^x)`` of eq. (2).

        The same values as :meth:`weights`, scattered into a vector over all ``N`` vertices
        (zero outside the hyper cube holding ``x``; the sum is one, eq. 4).

        Args:
            x: one point ``(n,)`` (a scalar if ``n == 1``) or a batch ``(B, n)``.

        Returns:
            float64 array of shape ``(N,)`` for one point or ``(B, N)`` for a batch.

        Raises:
            TypeError: ``x`` is not numeric.
            ValueError: ``x`` has the wrong shape or a value that is not finite.
        """

    @overload
    def nearest(self, x: _Point) -> int:
        """The index of the dominant vertex: the largest contribution value of eq. (2).

        This is the vertex nearest to ``x`` on every axis (ties, exactly between two
        vertices, go to the lower index). :class:`TabularQ` quantizes states and actions
        with it, and :class:`UpdateTiming` watches its contribution value (section 3.3).

        Args:
            x: one point ``(n,)`` (a scalar if ``n == 1``) or a batch ``(B, n)``.

        Returns:
            An ``int`` for one point, an int64 array of shape ``(B,)`` for a batch.

        Raises:
            TypeError: ``x`` is not numeric.
            ValueError: ``x`` has the wrong shape or a value that is not finite.
        """
    @overload
    def nearest(self, x: _Batch) -> NDArray[np.int64]: ...
    @overload
    def nearest(self, x: ArrayLike) -> int | NDArray[np.int64]: ...

    def __eq__(self, other: object, /) -> bool:
        """Equal to another :class:`Grid` with the same breakpoints on every axis."""

    def __hash__(self) -> int: ...
    def __getstate__(self) -> dict[str, object]:
        """The grid's state: ``axis_<k>`` (the breakpoints of axis ``k``, 1-D float64) and
        ``uniform`` (whether it was built evenly spaced). :meth:`from_state` reads it back;
        pickling and a learner's state (under ``state_`` and ``action_``) use the same keys.
        """

    @classmethod
    def from_state(cls, state: dict[str, object]) -> Grid:
        """Rebuilds a grid from the dict :meth:`__getstate__` returned.

        An evenly spaced grid comes back evenly spaced (with its O(1) cell lookup) only if
        ``Grid(low, high, num)`` reproduces the saved breakpoints exactly.

        Raises:
            ValueError: a key is missing or damaged (the message names it), or the
                breakpoints are not a valid grid.
        """

@disjoint_base
class QLearner:
    """A Q-learner on grids of representative states and actions.

    The common interface of :class:`ContinuousQ` (the paper's method) and :class:`TabularQ`
    (standard Q-learning, its baseline); it cannot be instantiated itself (``TypeError``),
    but ``isinstance(learner, QLearner)`` holds for both and ``QLearner.from_state`` rebuilds
    either.

    A learner's state is its two grids, the learning rate ``alpha``, the discount factor
    ``gamma`` and the table ``Q_ij`` (``N`` representative states x ``M`` representative
    actions, all zero at construction: step 1 of the algorithm). It holds no random
    generator: exploration belongs to whoever drives it (``cvq.Agent``, ``cvq.data.collect``),
    and ``fit(shuffle=seed)`` seeds its own permutations. It is thread-safe: batch work runs
    with the interpreter released and other threads may read the learner meanwhile.
    :meth:`__getstate__` and :meth:`from_state` serve ``pickle``, ``copy`` and the ``.npz``
    files of ``cvq.save`` / ``cvq.load`` alike.
    """

    @property
    def state_grid(self) -> Grid:
        """The grid of representative states (``n`` axes, ``N`` vertices)."""

    @property
    def action_grid(self) -> Grid:
        """The grid of representative actions (``m`` axes, ``M`` vertices)."""

    @property
    def alpha(self) -> float:
        """The learning rate ``alpha`` of eq. (1) and (9), in (0, 1].

        Assignable; a value outside (0, 1] raises ``ValueError`` and leaves it unchanged.
        """

    @alpha.setter
    def alpha(self, alpha: float) -> None: ...
    @property
    def gamma(self) -> float:
        """The discount factor ``gamma`` of eq. (1) and (9), in [0, 1).

        Assignable; a value outside [0, 1) raises ``ValueError`` and leaves it unchanged.
        """

    @gamma.setter
    def gamma(self, gamma: float) -> None: ...
    @property
    def q(self) -> NDArray[np.float64]:
        """The table ``Q_ij`` as an ``(N, M)`` float64 array (a copy).

        Row ``i`` is representative state ``i`` (``state_grid.vertices[i]``), column ``j``
        representative action ``j``. Assign an array of the same shape to replace the whole
        table; a wrong shape or a non-finite value raises ``ValueError`` and leaves the table
        unchanged, a non-numeric value raises ``TypeError``.
        """

    @q.setter
    def q(self, value: ArrayLike) -> None: ...
    def greedy_indices(self) -> NDArray[np.int64]:
        """The greedy policy on the representative states: ``argmax_j Q_ij`` for every ``i``.

        The indices ``e(argmax_j Q_ij)`` of eq. (6) selects (ties go to the lowest ``j``);
        useful to see when learning stops changing the policy.

        Returns:
            int64 array of shape ``(N,)`` with values in ``[0, M)``.
        """

    @overload
    def q_value(self, x: _Point, u: _Point) -> float:
        """The action value ``Q(x, u)`` of a continuous state and action.

        :class:`ContinuousQ`: eq. (5), ``Q(x, u) = sum_i sum_j w_i^x w_j^u Q_ij``.
        :class:`TabularQ`: ``Q(s, a)`` of the nearest state and action vertices.

        Args:
            x: state, ``(n,)`` (a scalar if ``n == 1``), or a batch ``(B, n)``.
            u: action, ``(m,)`` (a scalar if ``m == 1``), or a batch ``(B, m)`` (also
                ``(B,)`` if ``m == 1``); a batch if and only if ``x`` is one, of the same
                length. On a discrete action set: action indices, ints in ``[0, N)``.

        Returns:
            A ``float`` for one pair, a float64 array of shape ``(B,)`` for a batch.

        Raises:
            TypeError: ``x`` or ``u`` is not numeric.
            ValueError: a wrong shape, one batch and one single point, batches of different
                lengths, or a value that is not finite.
        """
    @overload
    def q_value(self, x: _Batch, u: _Batch) -> NDArray[np.float64]: ...
    @overload
    def q_value(self, x: ArrayLike, u: ArrayLike) -> float | NDArray[np.float64]: ...

    @overload
    def max_q(self, x: _Point) -> float:
        """``max Q`` at ``x``, eq. (8): the value of acting greedily from ``x``.

        :class:`ContinuousQ`: ``sum_i sum_j w_i^x w_j^{u*} Q_ij`` with the optimal action
        contribution vector ``w^{x*}`` of eq. (6) (see :meth:`greedy_contribution`); this is
        the bootstrap term of eq. (9). :class:`TabularQ`: ``max_j Q(s, j)`` at the nearest
        state vertex ``s`` (eq. 1).

        Args:
            x: state, ``(n,)`` (a scalar if ``n == 1``), or a batch ``(B, n)``.

        Returns:
            A ``float`` for one state, a float64 array of shape ``(B,)`` for a batch.

        Raises:
            TypeError: ``x`` is not numeric.
            ValueError: ``x`` has the wrong shape or a value that is not finite.
        """
    @overload
    def max_q(self, x: _Batch) -> NDArray[np.float64]: ...
    @overload
    def max_q(self, x: ArrayLike) -> float | NDArray[np.float64]: ...

    def greedy_contribution(self, x: ArrayLike) -> NDArray[np.float64]:
        """The optimal action contribution vector ``w^{x*}`` of eq. (6).

        :class:`ContinuousQ`: ``w^{x*} = sum_i w_i^x e(argmax_j Q_ij)``, the state
        contributions moved onto each representative state's best action (ties go to the
        lowest action index); it sums to one. :class:`TabularQ`: one-hot at the best action
        of the nearest state vertex.

        Args:
            x: state, ``(n,)`` (a scalar if ``n == 1``), or a batch ``(B, n)``.

        Returns:
            float64 array of shape ``(M,)`` for one state or ``(B, M)`` for a batch.

        Raises:
            TypeError: ``x`` is not numeric.
            ValueError: ``x`` has the wrong shape or a value that is not finite.
        """

    def greedy_action(self, x: ArrayLike) -> NDArray[np.float64] | NDArray[np.int64]:
        """The greedy continuous motor command ``u*`` of eq. (7), or on a discrete action set
        the greedy action's index.

        :class:`ContinuousQ`: ``u* = sum_j w_j^{u*} u^j``, the representative actions mixed
        by the optimal action contribution vector of eq. (6), so the command varies
        continuously with ``x``; on a discrete set (:meth:`Grid.discrete`), which cannot be
        blended, the representative action maximising the interpolated Q,
        ``argmax_j sum_i w_i^x Q_ij``. :class:`TabularQ`: the representative action of
        ``argmax_j Q(s, j)`` at the nearest state vertex ``s``. Ties go to the lowest index.

        Args:
            x: state, ``(n,)`` (a scalar if ``n == 1``), or a batch ``(B, n)``.

        Returns:
            float64 array of shape ``(m,)`` for one state or ``(B, m)`` for a batch (always
            an array, also when ``m == 1``). On a discrete action set: int64, a 0-d array
            for one state (what a gymnasium ``Discrete`` space's ``contains`` accepts) or
            shape ``(B,)`` for a batch.

        Raises:
            TypeError: ``x`` is not numeric.
            ValueError: ``x`` has the wrong shape or a value that is not finite.
        """

    def update(
        self,
        x: ArrayLike,
        u: ArrayLike,
        r: SupportsFloat,
        x_next: ArrayLike,
        terminal: _Flag = False,
    ) -> float:
        """Learns one transition ``(x, u, r, x_next)``.

        :class:`ContinuousQ`, eq. (9): every ``Q_ij`` with ``w_i^x w_j^u > 0`` moves toward
        the same target ``r + gamma max Q(x_next)`` (eq. 8, computed before the update),
        ``Q_ij <- (1 - alpha w_i^x w_j^u) Q_ij + alpha w_i^x w_j^u target``.
        :class:`TabularQ`, eq. (1), on the nearest state and action vertices. A terminal
        transition bootstraps nothing: the target is ``r``.

        Args:
            x: the state, shape ``(n,)`` (a scalar if ``n == 1``).
            u: the action taken, shape ``(m,)`` (a scalar if ``m == 1``); on a discrete
                action set its index, an int in ``[0, N)`` (else an error naming ``u``).
            r: the reward (a Python or numpy scalar).
            x_next: the next state, shape ``(n,)``.
            terminal: whether ``x_next`` ends the episode; a ``bool`` or numpy bool.

        Returns:
            The TD error ``target - Q(x, u)``, with ``Q(x, u)`` before the update.

        Raises:
            TypeError: an array argument is not numeric, ``r`` is not a real number, or
                ``terminal`` is not a bool (``1`` and ``0`` are refused).
            ValueError: a wrong shape, a batch (use :meth:`update_batch`), or a value that
                is not finite. Nothing is learned then.
        """

    def update_batch(
        self,
        x: ArrayLike,
        u: ArrayLike,
        r: ArrayLike,
        x_next: ArrayLike,
        terminal: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        """Learns a batch of transitions, applied in order as by :meth:`update` (eq. 9 / 1).

        Row ``b`` is learned after row ``b - 1``, so the result equals a loop over
        :meth:`update`. Every row is checked before any is learned; the interpreter is
        released meanwhile.

        Args:
            x: states, shape ``(B, n)`` (``(B,)`` also serves if ``n == 1``).
            u: actions, shape ``(B, m)`` (``(B,)`` also serves if ``m == 1``).
            r: rewards, shape ``(B,)``.
            x_next: next states, shape ``(B, n)``.
            terminal: ``(B,)`` booleans (or 0/1), or None for no terminal transition.

        Returns:
            The TD errors of the rows, float64 array of shape ``(B,)``.

        Raises:
            TypeError: an argument is not numeric.
            ValueError: a wrong shape, different batch lengths, a ``terminal`` value other
                than 0/1, or a value that is not finite. Nothing is learned then.
        """

    def fit(
        self,
        x: ArrayLike,
        u: ArrayLike,
        r: ArrayLike,
        x_next: ArrayLike,
        terminal: ArrayLike | None = None,
        epochs: int = 1,
        shuffle: SupportsIndex | None = None,
    ) -> NDArray[np.float64]:
        """Offline replay of a fixed data set: ``epochs`` sweeps of :meth:`update_batch`.

        The paper gives one set of experiences to both methods; this replays it. Each sweep
        goes through the rows in order, or, with ``shuffle=seed``, in a fresh permutation
        drawn from a xoshiro256++ generator seeded with ``seed``.

        Args:
            x, u, r, x_next, terminal: the data set, shapes as in :meth:`update_batch`.
            epochs: number of sweeps, >= 0 (0 learns nothing).
            shuffle: None to sweep in order, or an int seed in [0, 2**64) for shuffled
                sweeps. Note that ``shuffle=0`` is a seed and shuffles.

        Returns:
            Each sweep's mean absolute TD error, float64 array of shape ``(epochs,)``.

        Raises:
            TypeError: an argument is not numeric, or ``shuffle`` is a bool or not an int.
            ValueError: as :meth:`update_batch`, ``shuffle`` outside [0, 2**64), or
                ``epochs`` negative.
        """

    def fit_until_stable(
        self,
        x: ArrayLike,
        u: ArrayLike,
        r: ArrayLike,
        x_next: ArrayLike,
        terminal: ArrayLike | None = None,
        *,
        max_sweeps: int = 300,
        patience: int = 5,
        min_sweeps: int = 1,
        shuffle: SupportsIndex | None = None,
        until_stable: bool = True,
        callback: Callable[[int, float, int], bool | None] | None = None,
    ) -> dict[str, Any]:
        """Offline replay of a fixed data set, sweep by sweep, until the greedy policy is stable.

        The data are checked once, and what does not change between sweeps (for
        :class:`ContinuousQ`, every contribution value of the data set) is computed once. Sweep
        ``k`` (from 0) goes through the rows in order, or with ``shuffle=seed`` in a permutation
        drawn from a fresh xoshiro256++ generator seeded with ``seed + k``: exactly what
        ``fit(..., epochs=1, shuffle=seed + k)`` does, so the result is bit for bit that of
        calling :meth:`fit` once per sweep. After each sweep the greedy snapshot
        (:meth:`greedy_indices`) is compared with the previous one; replay stops once it has
        not changed for ``patience`` sweeps (and at least ``min_sweeps`` ran), or after
        ``max_sweeps``; with ``until_stable=False`` it always runs ``max_sweeps``.

        Args:
            x, u, r, x_next, terminal: the data set, shapes as in :meth:`update_batch`.
            max_sweeps: sweeps at most, >= 1.
            patience: sweeps without a change that count as stable, >= 1.
            min_sweeps: sweeps at least before stopping as stable, >= 0.
            shuffle: None to sweep in order, or an int seed in [0, 2**64) with
                ``shuffle + max_sweeps - 1`` below 2**64.
            until_stable: False to run ``max_sweeps`` sweeps whatever happens.
            callback: called as ``callback(sweep, td, changed)`` after each sweep (with the
                learner free to read); returning ``False`` stops the replay there. The sweeps
                themselves run with the interpreter detached. An exception it raises
                propagates, and the sweeps done so far stay learned.

        Returns:
            A dict: ``sweeps`` (how many ran), ``converged`` (stopped as stable), ``td`` (each
            sweep's mean absolute TD error), ``changed`` (representative states whose greedy
            action changed, per sweep), ``patience``.

        Raises:
            TypeError: an argument is not numeric, or ``shuffle`` is a bool or not an int.
            ValueError: as :meth:`update_batch`; an empty data set (``x``); ``max_sweeps`` or
                ``patience`` below 1, ``min_sweeps`` negative, ``shuffle`` out of range. Nothing
                is learned then.
        """

    def __getstate__(self) -> dict[str, object]:
        """The learner's whole state, as plain values and numpy arrays.

        Keys: ``kind`` (``"ContinuousQ"`` or ``"TabularQ"``), ``alpha``, ``gamma``, ``q``
        (the ``(N, M)`` table), and for each grid (``state``, ``action``) its breakpoints
        ``<grid>_axis_<k>`` (1-D float64, one per axis) and ``<grid>_uniform`` (whether it
        was built evenly spaced). :meth:`from_state` reads it back; pickling and the ``.npz``
        files of ``cvq.save`` both go through this pair.
        """

    @classmethod
    def from_state(cls, state: dict[str, object]) -> Self:
        """Rebuilds a learner from the dict :meth:`__getstate__` returned.

        ``ContinuousQ.from_state`` and ``TabularQ.from_state`` require the state to hold
        that class; ``QLearner.from_state`` returns whichever it holds. Scalars may be
        Python values or 0-d numpy arrays.

        Raises:
            ValueError: a key is missing or damaged (the message names it), the state holds
                the other class or an unknown kind, or the values are not a valid learner
                (e.g. ``q`` of the wrong shape). Nothing is built then.
        """


@final
class ContinuousQ(QLearner):
    """Continuous valued Q-learning (Takahashi, Takeda and Asada, 1999), section 3.2.

    States and actions are represented by contribution vectors over representative states
    and actions (eq. 2-4, :class:`Grid`). The action value of any pair is
    ``Q(x, u) = sum_ij w_i^x w_j^u Q_ij`` (eq. 5); the greedy action is the
    contribution-weighted mix of each representative state's best representative action
    (eq. 6-7); ``max Q`` is eq. (8); one transition moves every contributing ``Q_ij``
    toward the same target (eq. 9). Use :class:`UpdateTiming` to decide when to learn
    (section 3.3).

    A discrete action set (``action_grid=Grid.discrete(k)``, a gymnasium ``Discrete(k)``)
    has one-hot action contributions ``w^u = e_u``: eq. (5) is ``sum_i w_i^x Q_iu``; the
    greedy action, which eq. (6)-(7) would blend, is instead the representative action
    maximising the interpolated Q, ``argmax_j sum_i w_i^x Q_ij``, and ``max Q`` is
    ``max_j sum_i w_i^x Q_ij``; the update is eq. (9) with the one-hot ``w^u``. Actions are
    then indices ``0 .. k-1`` (an int, or ``(B,)`` for a batch).

    Example::

        >>> import numpy as np, cvq
        >>> states = cvq.Grid([0, 0], [256, 220], [9, 9])
        >>> actions = cvq.Grid([-1, -1], [1, 1], [5, 5])
        >>> q = cvq.ContinuousQ(states, actions, alpha=0.2, gamma=0.9)
        >>> x = np.array([[40.0, 30.0], [200.0, 100.0]])
        >>> u = np.array([[0.5, -0.5], [1.0, 1.0]])
        >>> td = q.update_batch(x, u, np.array([1.0, 0.0]), x[::-1])
        >>> q.greedy_action([40.0, 30.0]).shape
        (2,)

    Args:
        state_grid: representative states, a :class:`Grid` with ``n`` axes (not a
            discrete set).
        action_grid: representative actions, a :class:`Grid` with ``m`` axes, or a
            discrete set (:meth:`Grid.discrete`).
        alpha: learning rate in (0, 1]; the paper uses 0.2.
        gamma: discount factor in [0, 1); the paper uses 0.9.

    Raises:
        TypeError: a grid is not a :class:`Grid`, or ``alpha``/``gamma`` are not real numbers.
        ValueError: ``alpha`` outside (0, 1], ``gamma`` outside [0, 1), or a table of more
            than 2**34 entries.
    """

    def __new__(
        cls,
        state_grid: Grid,
        action_grid: Grid,
        alpha: float = 0.2,
        gamma: float = 0.9,
    ) -> Self: ...

@final
class TabularQ(QLearner):
    """Standard one-step Q-learning (eq. 1) on the same grids, the paper's baseline.

    A state or action is quantized to its nearest representative (:meth:`Grid.nearest`,
    the vertex with the largest contribution value, ties to the lowest index); ``Q(x, u)``
    is ``Q(s, a)`` of the nearest pair, the greedy action is the representative action of
    ``argmax_j Q(s, j)`` and :meth:`update` applies eq. (1) to one entry. The interface,
    arguments and errors are those of :class:`ContinuousQ`.

    Args:
        state_grid: representative states, a :class:`Grid` with ``n`` axes (not a
            discrete set).
        action_grid: representative actions, a :class:`Grid` with ``m`` axes, or a
            discrete set (:meth:`Grid.discrete`).
        alpha: learning rate in (0, 1].
        gamma: discount factor in [0, 1).

    Raises:
        TypeError: as :class:`ContinuousQ`.
        ValueError: as :class:`ContinuousQ`.
    """

    def __new__(
        cls,
        state_grid: Grid,
        action_grid: Grid,
        alpha: float = 0.2,
        gamma: float = 0.9,
    ) -> Self: ...

@final
class UpdateTiming:
    """The paper's "time to update" (section 3.3): when to apply eq. (9).

    One physical action often does not change the quantized state, and learning after every
    camera frame would underestimate Q (the "state-action deviation problem"). Fed the state
    at every frame, an ``UpdateTiming`` says when to learn: "the moment when the contribution
    value of the representative state which has maximum value reaches the maximum, and the
    moment when the situation doesn't change for a specific period".

    :meth:`step` returns True (fires) when

    * ``"peak"``: the contribution value of the dominant representative state (the vertex
      with the largest contribution, :meth:`Grid.nearest`) has passed its maximum: it fell
      more than ``hysteresis`` below its running maximum while the same vertex stayed
      dominant. At most once per dominance period and, unless ``same_vertex=True``, only at a
      vertex other than the one of the last update (the quantized state must have changed);
    * ``"timeout"``: ``timeout`` frames passed without an update;
    * ``"terminal"``: always, on a terminal frame (goal reached, ball lost).

    After each firing the timing re-anchors at the current state. An experience is then (x
    at the last update, the action held since, the reward, x now, terminal).

    Example::

        >>> timing = cvq.UpdateTiming(states, timeout=30)
        >>> timing.reset(x0)
        >>> for x, done in frames:
        ...     if timing.step(x, terminal=done):
        ...         learner.update(x_anchor, u, r, x, terminal=done)

    Args:
        state_grid: the representative states whose contribution values are watched.
        timeout: frames without an update after which it fires anyway, >= 1.
        hysteresis: how far (in contribution value, 0..1) the dominant contribution must fall
            below its maximum to count as a peak; absorbs sensor noise. Finite and >= 0.
        same_vertex: also count a peak at the vertex of the last update.

    Raises:
        TypeError: ``state_grid`` is not a :class:`Grid` or an argument has the wrong type.
        ValueError: ``timeout`` < 1, or ``hysteresis`` negative or not finite.
    """

    def __new__(
        cls,
        state_grid: Grid,
        timeout: int = 30,
        hysteresis: float = 0.01,
        same_vertex: bool = False,
    ) -> Self: ...
    def reset(self, x: ArrayLike) -> None:
        """Starts an episode: ``x`` counts as the state at the last update (the anchor).

        Calling :meth:`step` first also works: the first frame then acts as ``reset`` and
        fires only if terminal.

        Args:
            x: the state, shape ``(n,)`` (a scalar if ``n == 1``).

        Raises:
            TypeError: ``x`` is not numeric.
            ValueError: ``x`` has the wrong shape, is a batch, or is not finite.
        """

    def step(self, x: ArrayLike, terminal: _Flag = False) -> bool:
        """Feeds one frame's state; True means "update now".

        After True, :attr:`reason` says why and the timing re-anchors at ``x``.

        Args:
            x: the state, shape ``(n,)`` (a scalar if ``n == 1``).
            terminal: whether this frame ends the episode (then it always fires).

        Returns:
            Whether to apply eq. (9) now, with ``x`` as the next state.

        Raises:
            TypeError: ``x`` is not numeric or ``terminal`` is not a bool.
            ValueError: ``x`` has the wrong shape, is a batch, or is not finite.
        """

    @property
    def reason(self) -> Literal["peak", "timeout", "terminal"] | None:
        """Why the last :meth:`step` fired, or None if it did not (or after :meth:`reset`)."""

    @property
    def frames_since_update(self) -> int:
        """Frames fed since the last update or reset (0 right after one)."""

    @property
    def dominant_vertex(self) -> int:
        """The dominant representative state (vertex index) of the last frame fed."""

    @property
    def anchor_vertex(self) -> int:
        """The dominant representative state (vertex index) at the last update or reset."""

    @property
    def timeout(self) -> int:
        """Frames without an update after which :meth:`step` fires anyway."""

    @property
    def hysteresis(self) -> float:
        """How far the dominant contribution value must fall below its maximum for a peak."""

    @property
    def same_vertex(self) -> bool:
        """Whether a peak at the vertex of the last update counts."""

    @property
    def state_grid(self) -> Grid:
        """The representative states whose contribution values are watched."""

    def __copy__(self) -> Self:
        """An exact copy, its place in the episode included; ``copy.deepcopy`` is the same,
        and so is a pickle (through :meth:`__getstate__` and :meth:`from_state`)."""

    def __deepcopy__(self, memo: object, /) -> Self: ...
    def __getstate__(self) -> dict[str, object]:
        """The timing's whole state, the open interval included: its settings (``timeout``,
        ``hysteresis``, ``same_vertex``), its place in the episode (``started``,
        ``frames_since_update``, ``dominant_vertex``, ``anchor_vertex``, ``anchor_value``,
        ``running_max``, ``armed``, ``period_fired``, ``reason``) and the state grid under
        ``state_`` (the keys of :meth:`Grid.__getstate__`). :meth:`from_state` reads it back.
        """

    @classmethod
    def from_state(cls, state: dict[str, object]) -> UpdateTiming:
        """Rebuilds a timing from the dict :meth:`__getstate__` returned; it goes on stepping
        exactly as the one that was saved would.

        Raises:
            ValueError: a key is missing or damaged, or the state is one no timing can be in
                (an interval of ``timeout`` frames or more, a vertex off the grid, a
                contribution value that is not finite); the message names the key.
        """

    def fire_times(self, trajectory: ArrayLike) -> NDArray[np.int64]:
        """Offline segmentation of a trajectory: the frames at which :meth:`step` fires.

        Uses a fresh timing with these settings (this one is not changed): row 0 is the
        reset state, rows 1.. are stepped as non-terminal frames.

        Args:
            trajectory: states, shape ``(T, n)`` (``(T,)`` also serves if ``n == 1``).

        Returns:
            The indices ``t`` (in ``1 .. T-1``) of the frames that fire, int64, increasing.

        Raises:
            TypeError: ``trajectory`` is not numeric.
            ValueError: ``trajectory`` has the wrong shape or a value that is not finite.
        """

# ---------------------------------------------------------------------------------------------
# The robot's camera (paper section 4.1): src/vision/ on nalgebra, wrapped by cvq.envs.camera.
# ---------------------------------------------------------------------------------------------

_BallTuple: TypeAlias = tuple[tuple[float, float], float, bool, bool]
_PanelTuple: TypeAlias = tuple[tuple[float, float], float, float, bool, bool]
"""(centroid (x, y) px, area px, visible, fully_in_view): the fields of ``cvq.envs.camera.BallImage``."""

_Vec3: TypeAlias = Sequence[float] | NDArray[np.floating]
_Vec2: TypeAlias = Sequence[float] | NDArray[np.floating]

@final
class Memory:
    """The experiences of online learning, kept and replayed as the agent goes (Dyna-style
    replay, the "memory-based" variant of the paper's future work).

    A ring of at most ``capacity`` experiences (x, u, r, x', terminal) of a learner's
    dimensions; once full, each new experience replaces the oldest. :meth:`learn` applies eq.
    (9) (or eq. 1 for a :class:`TabularQ`) to a new experience, stores it, then learns
    ``replays`` stored experiences drawn uniformly with replacement, all in the core. The draws
    come from a SplitMix64 generator seeded by ``seed`` whose state is one integer
    (:meth:`__getstate__`), so a saved memory resumes draw for draw.

    Example::

        >>> memory = cvq.Memory(learner, capacity=50_000, seed=0)
        >>> td = memory.learn(learner, x, u, r, x_next, terminal=False, replays=10)

    Args:
        learner: the learner whose state and action dimensions the memory takes.
        capacity: experiences kept at most, an int >= 1.
        seed: the replay draws' seed, an int in [0, 2**64) (None: 0).

    Raises:
        ArgumentError: ``capacity`` below 1, or ``seed`` out of range.
        TypeError: a ``capacity`` or ``seed`` that is not an int.
    """

    def __new__(cls, learner: QLearner, capacity: SupportsIndex, seed: SupportsIndex | None = None) -> Self: ...
    def __len__(self) -> int: ...
    @property
    def capacity(self) -> int: ...
    def learn(self, learner: QLearner, x: ArrayLike, u: ArrayLike, r: float, x_next: ArrayLike,
              terminal: bool = False, replays: SupportsIndex = 0) -> float:
        """Learns one experience (eq. 9), stores it, then replays ``replays`` stored experiences
        drawn uniformly (the new one among them), one after the other.

        Returns:
            The TD error r + gamma maxQ(x') - Q(x, u) of the new experience, before its update.

        Raises:
            ArgumentError: an experience that does not fit the learner (``x``, ``u``, ``r``,
                ``x_next`` named), a ``learner`` of other dimensions than the memory's, or a
                negative ``replays``; nothing is learned or stored then.
            TypeError: a non-numeric argument or a ``replays`` that is not an int.
        """

    def replay(self, learner: QLearner, count: SupportsIndex) -> NDArray[np.int64]:
        """Learns ``count`` stored experiences drawn uniformly with replacement (eq. 9 each, in
        the order drawn) and returns their indices into :meth:`arrays` (empty for an empty
        memory, which learns nothing)."""

    def arrays(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                              NDArray[np.float64], NDArray[np.bool_]]:
        """The stored experiences ``(X, U, R, X_next, terminal)`` in ring order (once full, the
        oldest is at the write position, not at 0)."""

    def __getstate__(self) -> dict[str, object]:
        """Everything the memory holds: ``n``, ``m``, ``capacity``, the ring's ``position``,
        the generator's state ``rng`` and the arrays ``x``, ``u``, ``r``, ``x_next``,
        ``terminal``; :meth:`from_state` reads it back."""

    @staticmethod
    def from_state(state: dict[str, object]) -> Memory:
        """Rebuilds a memory from :meth:`__getstate__`'s dict; it replays exactly as the saved
        one would.

        Raises:
            ValueError: a key missing or damaged, or arrays whose sizes do not agree (the
                message names the key).
        """


@final
class OnlineRun:
    """The per-frame loop of online learning in the core: one call per frame of the env.

    At the opening of each update interval the action is epsilon-greedy (eq. 6-7, or a
    uniformly random one with probability epsilon), held until the next time to update of
    ``timing`` (section 3.3; None: every frame), when eq. (9) learns the interval's experience
    (x at the opening, the action held, the rewards summed since, x now, terminated) and
    ``memory`` replays ``replays`` stored ones. Epsilon falls linearly from
    ``exploration_initial_eps`` to ``exploration_final_eps`` over the first
    ``exploration_fraction`` of ``total_timesteps`` frames (SB3's DQN schedule). The random
    draws continue numpy's ``PCG64`` stream from ``generator`` and are those of
    ``Generator.random`` (the coin, drawn only when 0 < epsilon < 1), ``Generator.uniform``
    (a Box's actions) and ``Generator.integers`` (a discrete set's), so a run here draws what
    :meth:`cvq.Agent.learn`'s Python loop draws; :attr:`generator` hands the state back.
    :meth:`cvq.Agent.learn` drives it for a plain env without a callback.

    Example::

        >>> run = cvq.OnlineRun(learner, 10_000, agent.np_random.bit_generator.state,
        ...                     timing=spec.update_timing(learner.state_grid))
        >>> obs, _ = env.reset(seed=0)
        >>> action = run.start(obs)
        >>> while action is not None:
        ...     obs, r, term, trunc, _ = env.step(action)
        ...     action = run.step(obs, r, term, trunc)
        ...     if term or trunc:
        ...         action = run.start(env.reset()[0])
        >>> agent.np_random.bit_generator.state = run.generator

    Args:
        learner: the learner that learns (and chooses the greedy actions).
        total_timesteps: the frame count at which the run ends (an int >= 1).
        generator: the state of a numpy ``PCG64`` (``Generator.bit_generator.state``).
        timing: a fresh :class:`UpdateTiming` on the learner's state grid, or None.
        memory: a :class:`Memory` of the learner's dimensions, or None.
        replays: stored experiences replayed per update (needs a memory; default 0).
        exploration_initial_eps, exploration_final_eps, exploration_fraction: the schedule
            (defaults 1.0, 0.5, 1.0).
        num_timesteps: the frame count the run starts at (below ``total_timesteps``; default 0).
        action_dtype: ``"float32"`` or ``"float64"``, a Box's actions' dtype.
        action_start: a Discrete space's first action (its actions are ``index + start``).

    Raises:
        ArgumentError: a schedule value out of range, ``num_timesteps`` not below
            ``total_timesteps``, or ``replays`` without a memory.
        ValueError: a generator state that is not PCG64's, a memory or timing that does not
            fit the learner, or another ``action_dtype``.
        TypeError: arguments of the wrong kind.
    """

    def __new__(cls, learner: QLearner, total_timesteps: SupportsIndex, generator: dict[str, Any], *,
                timing: UpdateTiming | None = None, memory: Memory | None = None,
                replays: SupportsIndex | None = None, exploration_initial_eps: float | None = None,
                exploration_final_eps: float | None = None, exploration_fraction: float | None = None,
                num_timesteps: SupportsIndex | None = None, action_dtype: str = "float32",
                action_start: int = 0) -> Self: ...
    def start(self, observation: ArrayLike) -> NDArray[Any] | int | None:
        """Opens an episode at its first observation: the action for its first frame (a Box's
        ``(m,)`` array clipped to the grid's box, or a Discrete space's int), or None when the
        frames are spent. An interval left open is dropped.

        Raises:
            ArgumentError: an ``observation`` that is not one state of finite numbers.
            TypeError: a non-numeric ``observation``.
        """

    def step(self, observation: ArrayLike, reward: SupportsFloat, terminated: object,
             truncated: object) -> NDArray[Any] | int | None:
        """One frame of the last action led to ``observation`` with ``reward``: learns at a time
        to update, and returns the next frame's action (the held one, or a new one when the
        interval closed), or None at the episode's end (call :meth:`start` after the env's
        reset) or when the frames are spent. ``terminated`` and ``truncated`` are read as
        ``bool()`` reads them.

        Raises:
            ArgumentError: an ``observation`` that is not one state of finite numbers, a reward
                that is not finite (nor the interval's sum), or a step before :meth:`start`
                (named ``step``); nothing changes then.
            TypeError: a non-numeric ``observation`` or ``reward``.
        """

    @property
    def num_timesteps(self) -> int:
        """Frames stepped, counted from the ``num_timesteps`` the run started at."""

    @property
    def exploration_rate(self) -> float:
        """The epsilon of the last action chosen."""

    @property
    def updates(self) -> int:
        """Experiences learned by eq. (9) so far (replays not counted)."""

    @property
    def generator(self) -> dict[str, Any]:
        """The generator's state, in numpy's ``PCG64`` form: set it as
        ``Generator.bit_generator.state`` to go on with the stream where the run left it."""


@final
class Camera:
    """The pinhole camera fixed on the robot, tilted down (see ``cvq.envs.camera``).

    Frames: the robot frame has its origin on the floor under the robot's centre, x forward,
    y left, z up (metres); the camera frame is OpenCV's, z along the optical axis, x right,
    y down; pixel (row i, column j) covers ``[j, j+1) x [i, i+1)`` and is sampled at its
    centre. The visual angles are half-angles, the principal point is the image centre and
    the camera height puts the centre of a ball ``goal_distance`` ahead on the optical axis:
    ``camera_height = ball_radius + (goal_distance - camera_x) * tan(tilt)``.

    Args (defaults: the paper's camera):
        width: image width, pixels (1 .. 16384); 256.
        height: image height, pixels (1 .. 16384); 220.
        half_angle_x_deg: half the horizontal field of view, degrees in (0, 90); 35.
        half_angle_y_deg: half the vertical field of view, degrees in (0, 90); 30.
        tilt_deg: tilt of the optical axis below the horizon, degrees in (-90, 90); 23.5.
        ball_radius: radius of the ball, metres (positive); 0.11.
        goal_distance: distance ahead at which a ball images at the principal point, metres;
            0.5.
        camera_x: the optical centre ahead of the robot's centre, metres; 0.
        near: near clipping plane of the renderer, metres (positive); 0.01.
        far: far clipping plane, metres (beyond ``near``; a ball beyond it is not seen); 20.

    Raises:
        ValueError: a value out of range (the message names it).
        TypeError: a value of the wrong type.

    Equal to another camera with the same values; pickles.
    """

    # defaults: the Rust core's CameraParams::default(), listed in Args
    def __new__(cls, width: int = ..., height: int = ..., half_angle_x_deg: float = ...,
                half_angle_y_deg: float = ..., tilt_deg: float = ...,
                ball_radius: float = ..., goal_distance: float = ..., camera_x: float = ...,
                near: float = ..., far: float = ...) -> Self: ...
    @property
    def width(self) -> int:
        """Image width, pixels."""
    @property
    def height(self) -> int:
        """Image height, pixels."""
    @property
    def half_angle_x_deg(self) -> float:
        """Half the horizontal field of view, degrees."""
    @property
    def half_angle_y_deg(self) -> float:
        """Half the vertical field of view, degrees."""
    @property
    def tilt_deg(self) -> float:
        """Tilt of the optical axis below the horizon, degrees."""
    @property
    def ball_radius(self) -> float:
        """Radius of the ball, metres."""
    @property
    def goal_distance(self) -> float:
        """Distance ahead at which the ball images at the principal point, metres."""
    @property
    def camera_x(self) -> float:
        """The optical centre ahead of the robot's centre, metres."""
    @property
    def near(self) -> float:
        """Near clipping plane, metres."""
    @property
    def far(self) -> float:
        """Far clipping plane, metres."""
    @property
    def fx(self) -> float:
        """Horizontal focal length, pixels: ``(width / 2) / tan(half_angle_x)``."""
    @property
    def fy(self) -> float:
        """Vertical focal length, pixels: ``(height / 2) / tan(half_angle_y)``."""
    @property
    def cx(self) -> float:
        """Principal point x, pixels: ``width / 2``."""
    @property
    def cy(self) -> float:
        """Principal point y, pixels: ``height / 2``."""
    @property
    def camera_height(self) -> float:
        """Height of the optical centre above the floor, metres."""
    @property
    def position(self) -> NDArray[np.float64]:
        """The optical centre in the robot frame, shape ``(3,)``."""
    @property
    def rotation(self) -> NDArray[np.float64]:
        """Robot frame to camera frame, shape ``(3, 3)``: rows are the camera axes (x right,
        y down, z optical) in robot coordinates."""
    @property
    def intrinsics(self) -> NDArray[np.float64]:
        """The 3x3 matrix K mapping camera-frame rays to homogeneous pixels."""

    def robot_to_camera(self, p_robot: ArrayLike) -> NDArray[np.float64]:
        """A robot-frame point in the camera frame: ``rotation @ (p - position)``.

        Args:
            p_robot: one point, shape ``(3,)``, or a batch, shape ``(N, 3)``.

        Returns:
            float64 of the input's shape.

        Raises:
            TypeError: ``p_robot`` is not numeric.
            ValueError: ``p_robot`` does not have 3 coordinates per point.
        """

    def project_point(self, p_robot: ArrayLike) -> NDArray[np.float64]:
        """The pixel (x, y) of a robot-frame point; no visibility check.

        Args:
            p_robot: one point, shape ``(3,)``, or a batch, shape ``(N, 3)``.

        Returns:
            float64 of shape ``(2,)`` or ``(N, 2)``; NaN or infinite for a point in the
            camera's focal plane.

        Raises:
            TypeError: ``p_robot`` is not numeric.
            ValueError: ``p_robot`` does not have 3 coordinates per point.
        """

    def project_ball(self, ball_robot: _Vec3) -> _BallTuple:
        """The ball's image region, as colour segmentation of a rendered frame would see it.

        Inside the frame the sphere images to an ellipse, the section of its tangent cone
        ``c c^T - k I`` by the image plane; its centroid (the conic's centre, not the
        projection of the ball centre) and area are computed in closed form. Where the
        ellipse crosses the border, or the image is not an ellipse (the ball reaches behind
        the camera's plane, or holds the camera), pixel centres are sampled (:meth:`rasterise`).
        A ball behind the camera, beyond the far plane or at a NaN position is not visible.

        Args:
            ball_robot: the ball centre in the robot frame, 3 numbers.

        Returns:
            ``((x, y), area, visible, fully_in_view)``.
        """

    def rasterise(self, ball_camera: _Vec3,
                  box: tuple[float, float, float, float] | None = None) -> _BallTuple:
        """The pixels whose central ray meets the ball, counted as segmentation counts them.

        Args:
            ball_camera: the ball centre in the *camera* frame, 3 numbers.
            box: ``(u_min, u_max, v_min, v_max)`` in pixels: only the pixels it touches are
                visited; None visits the whole image.

        Returns:
            ``((x, y), area, visible, fully_in_view)`` with ``fully_in_view`` False.
        """

    def project_panel(self, base_position: _Vec3, base_rotation: Sequence[float],
                      corners_world: Sequence[_Vec3], base_height: float = 0.0) -> _PanelTuple:
        """The image of a planar polygon in the world (the goal's panel), as colour
        segmentation of a rendered frame would see it.

        The corners go to the robot frame (as :func:`ball_in_robot_frame`) and to the camera
        frame; the polygon is clipped to the depth range [near, far] and projected (a planar
        rectangle images to a quadrilateral), clipped to the image rectangle
        (Sutherland-Hodgman), and its area centroid, area and x extent are taken. Nothing in
        front of it is modelled: a ball hiding part of the panel changes the rendered region,
        not this one.

        Args:
            base_position: the base link's world position, 3 numbers.
            base_rotation: its rotation matrix, row-major (``getMatrixFromQuaternion``).
            corners_world: the polygon's vertices in order around it, each 3 numbers (world).
            base_height: the height of the base link's origin above the robot frame's.

        Returns:
            ``((x, y), area, width, visible, fully_in_view)``: the area centroid (px), the area
            (px), the width along the image x axis (px), whether any of it is in view, whether
            all of it is. A NaN corner or nothing left after clipping is not visible.
        """

    def view_matrix(self, base_position: _Vec3, base_rotation: Sequence[float],
                    base_height: float = 0.0) -> list[float]:
        """pybullet's (OpenGL, column-major, 16 floats) view matrix of the camera.

        Args:
            base_position: the robot base link's position in the world.
            base_rotation: its rotation matrix, 9 floats row-major, as
                ``pybullet.getMatrixFromQuaternion`` returns it.
            base_height: height of the base link's origin above the robot frame's origin.
        """

    def projection_matrix(self, pixel_centres: bool = True) -> list[float]:
        """pybullet's (OpenGL, column-major, 16 floats) projection matrix of the intrinsics.

        ``pixel_centres=False`` gives ``computeProjectionMatrixFOV(2 * half_angle_y,
        tan(hx) / tan(hy), near, far)``; ``True`` shifts the image by half a pixel in x and y,
        because pybullet's TinyRenderer samples pixels at their corners.
        """

    def ball_window(self, ball_robot: _Vec3,
                    margin: float = 2.0) -> tuple[int, int, int, int, bool] | None:
        """The window of the image sure to hold every pixel of the ball, to render only it.

        The bounding box of the ball's elliptical image (the closed form of
        :meth:`project_ball`), widened by ``margin`` pixels on every side, rounded out to
        whole pixels and clipped to the image.

        Args:
            ball_robot: the ball centre in the robot frame, 3 numbers.
            margin: pixels added on every side, in ``[0, 1e6)``; 2.

        Returns:
            ``(x0, y0, width, height, inside)``: columns ``x0 .. x0 + width`` and rows
            ``y0 .. y0 + height``, and whether the whole ellipse lies inside the image; None
            when the ball is not seen or its image is not an ellipse (the camera inside the
            ball, or the ball reaching behind the camera's plane).

        Raises:
            ValueError: ``margin`` out of range.
        """

    def ball_out_of_sight(self, ball_robot: _Vec3, margin: float = 2.0) -> bool:
        """Whether a frame rendered with a mesh inscribed in the ball's sphere holds no pixel
        of the ball, for sure.

        pybullet's TinyRenderer draws the sphere as the convex hull of points on it, which
        images inside the sphere's ellipse; so when the ball lies wholly behind the camera's
        plane, or its ellipse widened by ``margin`` pixels lies wholly outside the image, no
        pixel can be ball. False whenever only a rendered frame can tell: an image that is not
        an ellipse (the camera inside the ball, the ball reaching behind the camera's plane),
        a ball beyond the far plane, a NaN position.

        Args:
            ball_robot: the ball centre in the robot frame, 3 numbers.
            margin: pixels added on every side of the ellipse's bounding box, in ``[0, 1e6)``;
                2 (float32 rounding in the renderer is far below a pixel).

        Returns:
            True when no pixel can hold the ball.

        Raises:
            cvq.ArgumentError: ``margin`` out of range.
        """

    def window_projection(self, window: tuple[int, int, int, int],
                          pixel_centres: bool = True) -> list[float]:
        """pybullet's projection matrix (column-major, 16 floats) that renders only ``window``.

        :meth:`projection_matrix` pre-multiplied by the scale and shift that map the window's
        part of normalised device coordinates onto ``[-1, 1]^2`` (an off-centre projection):
        ``getCameraImage(width, height, view, this)`` then gives the window's pixels of the
        whole frame.

        Args:
            window: ``(x0, y0, width, height)`` in pixels, non-empty and inside the image.
            pixel_centres: as in :meth:`projection_matrix`.

        Raises:
            ValueError: ``window`` is empty or reaches out of the image.
        """

    def __getnewargs__(self) -> tuple[int, int, float, float, float, float, float, float,
                                      float, float]: ...
    def __eq__(self, other: object, /) -> bool: ...
    __hash__: ClassVar[None]  # type: ignore[assignment]

def segment_ball(rgb: NDArray[np.uint8]) -> _BallTuple:
    """Finds the orange ball by colour in an ``(H, W, 3)`` or ``(H, W, 4)`` uint8 image.

    Ball pixels: ``R >= 40``, ``5 G <= 4 R``, ``20 B <= 7 R`` and ``5 G >= R``. The centroid
    is (mean column + 0.5, mean row + 0.5); ``fully_in_view`` is True when no ball pixel is
    on the border. The array is read in place, whatever its strides.

    Returns:
        ``((x, y), area, visible, fully_in_view)``.

    Raises:
        TypeError: ``rgb`` is not a 3-D uint8 numpy array.
        ValueError: ``rgb`` has neither 3 nor 4 channels.
    """

def segment_window(rgb: NDArray[np.uint8], window: tuple[int, int, int, int],
                   frame: tuple[int, int]) -> tuple[_BallTuple, bool]:
    """:func:`segment_ball` of a whole frame, from the frame's ``window`` alone.

    The centroid, area and visibility are those of the whole frame (in its coordinates) when
    every ball pixel of the frame lies in the window; ``fully_in_view`` looks at the frame's
    border. The flag says whether a ball pixel touches an edge of the window inside the
    frame: then the ball may reach beyond the window and only the whole frame can tell.

    Args:
        rgb: the window's pixels, ``(height, width, 3 or 4)`` uint8.
        window: ``(x0, y0, width, height)`` of the window in the frame.
        frame: ``(width, height)`` of the whole frame.

    Returns:
        ``(((x, y), area, visible, fully_in_view), touches_an_inner_edge)``.

    Raises:
        TypeError: ``rgb`` is not a 3-D uint8 numpy array.
        ValueError: ``rgb`` does not have the window's size or 3 or 4 channels, or the window
            does not fit in the frame.
    """

def ball_in_robot_frame(base_position: _Vec3, base_rotation: Sequence[float],
                        ball_position: _Vec3,
                        base_height: float = 0.0) -> tuple[float, float, float]:
    """The ball centre in the robot frame from the world poses pybullet reports.

    Args:
        base_position: the robot base link's position in the world.
        base_rotation: its rotation matrix, 9 floats row-major
            (``pybullet.getMatrixFromQuaternion``).
        ball_position: the ball centre in the world.
        base_height: height of the base link's origin above the robot frame's origin.

    Returns:
        ``(x forward, y left, z up)`` in metres.
    """

def ground_point(origin: _Vec2, heading: float, distance: float,
                 bearing_deg: float) -> tuple[float, float]:
    """The floor point ``distance`` m from ``origin`` (x, y) at ``bearing_deg`` degrees to the
    left of ``heading`` (radians; negative bearings to the right)."""

def planar_to_world(heading: float, v: _Vec2) -> tuple[float, float]:
    """A planar vector ``v`` given in a frame whose heading is ``heading`` radians, in world
    axes."""

# ---------------------------------------------------------------------------------------------
# Refining the state space where the optimal action is discontinuous (the authors' follow-ups):
# src/learning/refine/, wrapped by cvq.refinement; the method and how it was chosen: docs/refinement.md.
# ---------------------------------------------------------------------------------------------

from typing import Any

__all__ += ["discontinuities", "refine_grid", "transfer_table", "cell_counts", "check_refinement"]

def discontinuities(state_grid: Grid, q: ArrayLike, actions: ArrayLike) -> dict[str, NDArray[Any]]:
    """The discontinuity measure of a learned table.

    For every representative state: its greedy representative action (ties to the lowest
    index, as the learners) and how decided it is, the gap between its best and second-best
    Q (infinite with one action). For every pair of neighbouring representative states (an
    *edge*: one step apart on one axis): how far apart their greedy actions are, and where
    along the edge the greedy choice switches, the point where eq. (5)'s linear interpolants
    of the two actions' Q cross.

    Args:
        state_grid: the table's representative states, ``N`` vertices.
        q: the table, shape ``(N, M)``.
        actions: the representative actions, shape ``(M, m)`` (``action_grid.vertices``).

    Returns:
        ``best`` (N,) int64, ``gap`` (N,) float64, and per edge, axis by axis with lower
        vertices increasing: ``axis``, ``lower``, ``upper`` (flat vertex indices, ``upper``
        one step above ``lower`` on ``axis``) int64, ``distance`` float64 in [0, 1] (the
        Euclidean distance of the two greedy actions, each action axis scaled by the span of
        the representative actions, over sqrt(m); 0 for the same action) and ``crossing``
        float64 in [0, 1] (0 at ``lower``, 1 at ``upper``).

    Raises:
        TypeError: an array is not numeric.
        ValueError: ``q`` or ``actions`` has the wrong shape or a value that is not finite.
    """

def refine_grid(
    state_grid: Grid,
    q: ArrayLike,
    actions: ArrayLike,
    data: ArrayLike,
    threshold: float,
    min_experiences: int,
    max_vertices: int,
) -> tuple[Grid, dict[str, Any]]:
    """One round of refinement where the table's greedy action is discontinuous.

    An edge is discontinuous when its two greedy actions differ by ``threshold`` or more (the
    ``distance`` of :func:`discontinuities`). A vertex whose action differs from both its
    neighbours along an axis (a *spike*) gets a box of breakpoints on every axis, at the same
    fraction ``tau`` of each adjacent interval, the smallest ``tau`` in 0.1, 0.15, ..., 0.5
    for which each cell at the vertex holds ``min_experiences``. Every other discontinuous
    edge gets a breakpoint at its crossing, clamped to [0.1, 0.9] of its interval and moved
    towards the middle until its cells' parts hold ``min_experiences``. Spikes go first,
    larger distances first; an interval receives one breakpoint per round; the grid keeps at
    most ``max_vertices`` vertices.

    A cell holds the start states that lie in it (each counted once: its contribution values
    sum to one over that cell's vertices; a point on a breakpoint counts in the cell above).
    Besides the cells the refinement is for, every cell a breakpoint divides either held fewer
    than ``min_experiences`` before (outside the data's support) or keeps at least that many
    in each part: a supported cell is never made thin.

    Args:
        state_grid: the table's representative states.
        q: the table, shape ``(N, M)``.
        actions: the representative actions, shape ``(M, m)``.
        data: the data set's start states, shape ``(K, n)`` (``(K,)`` when ``n == 1``).
        threshold: the action distance from which an edge is discontinuous, >= 0.
        min_experiences: the least data a refined cell holds, >= 1.
        max_vertices: the most vertices the refined grid may have, >= 1.

    Returns:
        The refined grid (equal to ``state_grid`` when nothing qualifies) and a report:
        ``insertions`` (a list of dicts: ``axis``, ``position``, ``fraction`` in its interval,
        ``cause`` ``"spike"`` with ``vertex`` or ``"edge"`` with ``lower`` and ``upper``, flat
        indices in ``state_grid``), ``discontinuous_edges`` and ``spikes`` (what the measure
        found).

    Raises:
        TypeError: an array is not numeric, or a number has the wrong type.
        ValueError: a negative or NaN ``threshold``, ``min_experiences < 1``,
            ``max_vertices < 1``, an empty ``data`` or one of another dimension, a wrong
            shape or a value that is not finite.
    """

def transfer_table(old_grid: Grid, q: ArrayLike, new_grid: Grid) -> NDArray[np.float64]:
    """A table carried to another grid by eq. (5): ``Q'(i', j) = sum_i w_i(x^{i'}) Q_ij``.

    Each new representative state takes the value eq. (5) gives at its position for each
    representative action (the actions are unchanged). On a vertex that ``old_grid`` has
    too, the row is copied exactly. Points outside ``old_grid``'s box are clamped to it.

    Args:
        old_grid: the grid ``q`` was learned on.
        q: the table, shape ``(N, M)``.
        new_grid: the grid to carry it to, with the same number of axes.

    Returns:
        The new table, shape ``(len(new_grid), M)``.

    Raises:
        TypeError: ``q`` is not numeric.
        ValueError: ``q`` has the wrong shape or a value that is not finite, or the grids
            have different numbers of axes (argument ``state_grid``).
    """

def cell_counts(state_grid: Grid, data: ArrayLike) -> NDArray[np.int64]:
    """How many of the data's start states each cell of the grid holds.

    The counting :func:`refine_grid` uses: each start state counts once, in the cell whose
    vertices get its contribution values (a point on a breakpoint in the cell above).

    Args:
        state_grid: the grid.
        data: start states, shape ``(K, n)`` (``(K,)`` when ``n == 1``).

    Returns:
        int64 array of the grid's shape minus one on every axis (one entry per cell).

    Raises:
        TypeError: ``data`` is not numeric.
        ValueError: an empty ``data``, one of another dimension, or a value not finite.
    """

def check_refinement(
    state_grid: Grid, data: ArrayLike, threshold: float, min_experiences: int, max_vertices: int
) -> None:
    """Checks the arguments of :func:`refine_grid` that do not depend on a table.

    Lets a caller reject bad input before any learning starts.

    Raises:
        TypeError: ``data`` is not numeric, or a number has the wrong type.
        ValueError: as :func:`refine_grid`.
    """
