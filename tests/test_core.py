"""The Python API of the core (cvq.Grid, cvq.ContinuousQ, cvq.TabularQ) against the literal
numpy implementation of the paper's equations 1-9 in tests/reference.py."""
from __future__ import annotations

import copy
import os
import pickle
import stat
import threading

import numpy as np
import pytest

import cvq
from loops import bounded
from reference import RefContinuousQ, RefGrid, RefTabularQ

TOL = 1e-12
LEARNERS = {"continuous": (cvq.ContinuousQ, RefContinuousQ), "tabular": (cvq.TabularQ, RefTabularQ)}


# --------------------------------------------------------------------------------------------
# random cases: 1-4 state axes x 1-2 action axes x (even | from_points)

def random_grid(rng, ndim, kind, max_num):
    low = rng.uniform(-5.0, 5.0, ndim)
    if kind == "even":
        high = low + rng.uniform(0.5, 10.0, ndim)
        num = rng.integers(2, max_num + 1, ndim)
        return cvq.Grid(low, high, num), RefGrid.uniform(low, high, num)
    points = []
    for k in range(ndim):
        widths = rng.uniform(0.05, 3.0, int(rng.integers(2, max_num + 1)) - 1)
        points.append(np.concatenate([[low[k]], low[k] + np.cumsum(widths)]))
    return cvq.Grid.from_points(points), RefGrid(points)


class Case:
    def __init__(self, seed, ns, na, kind):
        self.seed, self.ns, self.na, self.kind = seed, ns, na, kind
        self.rng = np.random.default_rng(1000 + seed)
        self.g, self.rg = random_grid(self.rng, ns, kind, 4 if ns == 4 else 5)
        self.ga, self.ra = random_grid(self.rng, na, kind, 4)

    def __repr__(self):
        return f"Case(seed={self.seed}, ns={self.ns}, na={self.na}, {self.kind})"

    def points(self, ref, count, outside=0.2, on_grid=0.25):
        """Random inputs: some outside the box, some exactly on vertices or on breakpoints."""
        rng = self.rng
        span = ref.high - ref.low
        x = rng.uniform(ref.low - outside * span, ref.high + outside * span, (count, ref.ndim))
        for b in range(count):
            p = rng.uniform()
            if p < on_grid / 2:
                x[b] = ref.vertices[rng.integers(len(ref))]
            elif p < on_grid:
                k = rng.integers(ref.ndim)
                x[b, k] = ref.points[k][rng.integers(ref.shape[k])]
        return x

    def states(self, count, **kw):
        return self.points(self.rg, count, **kw)

    def actions(self, count, **kw):
        return self.points(self.ra, count, **kw)

    def transitions(self, count):
        rng = self.rng
        X, U, Xn = self.states(count), self.actions(count), self.states(count)
        R = rng.normal(size=count)
        T = rng.uniform(size=count) < 0.2
        return X, U, R, Xn, T

    def random_q(self):
        return self.rng.normal(size=(len(self.rg), len(self.ra)))


CASES = [
    (ns, na, kind)
    for ns in (1, 2, 3, 4)
    for na in (1, 2)
    for kind in ("even", "points")
]


@pytest.fixture(params=range(len(CASES)), ids=[f"s{a}a{b}-{k}" for a, b, k in CASES])
def case(request):
    return Case(request.param, *CASES[request.param])


@pytest.fixture(params=sorted(LEARNERS))
def kind(request):
    return request.param


def make(case, kind, alpha=0.2, gamma=0.9):
    cls, ref = LEARNERS[kind]
    return cls(case.g, case.ga, alpha=alpha, gamma=gamma), ref(case.rg, case.ra, alpha, gamma)


def scatter(idx, w, n):
    d = np.zeros(n)
    np.add.at(d, idx, w)
    return d


def small_grids():
    return cvq.Grid([0.0, 0.0], [4.0, 2.0], [5, 3]), cvq.Grid([-1.0], [1.0], [3])


def small_learner(kind, **kw):
    g, ga = small_grids()
    return LEARNERS[kind][0](g, ga, **kw)


# --------------------------------------------------------------------------------------------
# Grid

def test_grid_attributes(case):
    g, r = case.g, case.rg
    assert g.ndim == r.ndim
    assert len(g) == len(r)
    assert tuple(g.shape) == r.shape and isinstance(g.shape, tuple)
    assert np.array_equal(np.asarray(g.low), r.low)
    assert np.array_equal(np.asarray(g.high), r.high)
    pts = g.points
    assert isinstance(pts, list) and len(pts) == r.ndim
    for p, q in zip(pts, r.points):
        p = np.asarray(p)
        assert p.dtype == np.float64 and p.shape == q.shape
        assert p[0] == q[0] and p[-1] == q[-1]
        if case.kind == "points":
            assert np.array_equal(p, q)
        else:
            np.testing.assert_allclose(p, q, rtol=0, atol=1e-12)
    v = g.vertices
    assert isinstance(v, np.ndarray) and v.dtype == np.float64 and v.shape == (len(r), r.ndim)
    if case.kind == "points":
        assert np.array_equal(v, r.vertices)
    else:
        np.testing.assert_allclose(v, r.vertices, rtol=0, atol=1e-12)
    # C order: q.reshape(*shape) lines up with the axes
    grid = np.stack(np.meshgrid(*pts, indexing="ij"), axis=-1).reshape(-1, r.ndim)
    assert np.array_equal(v, grid)


def test_grid_weights_match_reference(case):
    g, r = case.g, case.rg
    X = case.states(24)
    corners = 2 ** r.ndim
    idx_b, w_b = g.weights(X)
    assert idx_b.shape == (24, corners) and w_b.shape == (24, corners)
    assert idx_b.dtype == np.int64 and w_b.dtype == np.float64
    dense_b = g.dense_weights(X)
    assert dense_b.shape == (24, len(r)) and dense_b.dtype == np.float64
    near_b = g.nearest(X)
    assert near_b.shape == (24,) and near_b.dtype == np.int64
    for b, x in enumerate(X):
        ref = r.dense_weights(x)
        idx, w = g.weights(x)
        assert idx.shape == (corners,) and w.shape == (corners,)
        assert idx.dtype == np.int64 and w.dtype == np.float64
        assert len(set(idx.tolist())) == corners, "the 2^n vertices of one cell"
        assert np.all((idx >= 0) & (idx < len(r)))
        assert np.all(w >= 0.0)
        assert abs(w.sum() - 1.0) < TOL
        np.testing.assert_allclose(scatter(idx, w, len(r)), ref, rtol=0, atol=TOL)
        d = g.dense_weights(x)
        assert d.shape == (len(r),)
        np.testing.assert_allclose(d, ref, rtol=0, atol=TOL)
        n = g.nearest(x)
        assert isinstance(n, (int, np.integer)) and n == r.nearest(x)
        # batch rows equal the single calls
        assert np.array_equal(idx_b[b], idx) and np.array_equal(w_b[b], w)
        assert np.array_equal(dense_b[b], d) and near_b[b] == n


def test_weights_nonnegative_sum_to_one(case):
    X = case.states(500, outside=0.5)
    idx, w = case.g.weights(X)
    assert np.all(w >= 0.0)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, rtol=0, atol=TOL)
    d = case.g.dense_weights(X)
    assert np.all(d >= 0.0)
    np.testing.assert_allclose(d.sum(axis=1), 1.0, rtol=0, atol=TOL)


def test_weights_at_vertices_are_exact(case):
    g = case.g
    V = g.vertices
    N = len(g)
    assert np.array_equal(g.dense_weights(V), np.eye(N))
    assert np.array_equal(g.nearest(V), np.arange(N))
    for i in range(0, N, max(1, N // 17)):
        assert np.array_equal(g.dense_weights(V[i]), np.eye(N)[i])
        assert g.nearest(V[i]) == i
        idx, w = g.weights(V[i])
        assert np.array_equal(scatter(idx, w, N), np.eye(N)[i])


def test_interpolation_reproduces_clamped_input(case):
    g = case.g
    X = case.states(50, outside=0.5)
    lo, hi = np.asarray(g.low), np.asarray(g.high)
    np.testing.assert_allclose(g.dense_weights(X) @ g.vertices, np.clip(X, lo, hi), rtol=0, atol=1e-9)


def test_outside_is_clamped(case):
    g = case.g
    X = case.states(40, outside=1.0)
    Xc = np.clip(X, np.asarray(g.low), np.asarray(g.high))
    np.testing.assert_allclose(g.dense_weights(X), g.dense_weights(Xc), rtol=0, atol=TOL)
    assert np.array_equal(g.nearest(X), g.nearest(Xc))
    far = np.full(case.ns, 1e300)
    np.testing.assert_allclose(g.dense_weights(far), np.eye(len(g))[-1], rtol=0, atol=TOL)
    assert g.nearest(-far) == 0


def test_footnote_1_cell_width_is_the_unit():
    # uneven breakpoints: the contribution value uses each cell's own width
    g = cvq.Grid.from_points([[0.0, 1.0, 5.0]])
    np.testing.assert_allclose(g.dense_weights([0.25]), [0.75, 0.25, 0.0], atol=TOL)
    np.testing.assert_allclose(g.dense_weights([2.0]), [0.0, 0.75, 0.25], atol=TOL)
    np.testing.assert_allclose(g.dense_weights([4.0]), [0.0, 0.25, 0.75], atol=TOL)
    g2 = cvq.Grid([0.0, 10.0], [2.0, 30.0], [2, 3])  # cells 2 x 10
    w = g2.dense_weights([0.5, 15.0])
    # axis 0: [0.75, 0.25]; axis 1: [0.5, 0.5, 0]
    np.testing.assert_allclose(w, [0.375, 0.375, 0.0, 0.125, 0.125, 0.0], atol=TOL)


def test_nearest_ties_go_to_the_lowest_index():
    g = cvq.Grid([0.0], [4.0], [5])
    assert g.nearest([0.5]) == 0 and g.nearest([1.5]) == 1 and g.nearest([3.5]) == 3
    g2 = cvq.Grid([0.0, 0.0], [2.0, 2.0], [3, 3])
    assert g2.nearest([0.5, 0.5]) == 0
    assert g2.nearest([1.5, 0.5]) == 3  # (1, 0)
    assert g2.nearest([1.0, 1.5]) == 4  # (1, 1)
    assert np.array_equal(g2.nearest([[0.5, 0.5], [1.5, 0.5], [1.0, 1.5]]), [0, 3, 4])


# --------------------------------------------------------------------------------------------
# learners against the reference

def assert_methods_match(l, ref, case, X, U):
    q_b = l.q_value(X, U)
    gc_b = l.greedy_contribution(X)
    ga_b = l.greedy_action(X)
    mq_b = l.max_q(X)
    B, M, m = X.shape[0], len(case.ra), case.na
    assert q_b.shape == (B,) and gc_b.shape == (B, M) and ga_b.shape == (B, m) and mq_b.shape == (B,)
    for a in (q_b, gc_b, ga_b, mq_b):
        assert isinstance(a, np.ndarray) and a.dtype == np.float64
    gi = l.greedy_indices()
    assert gi.dtype == np.int64 and gi.shape == (len(case.rg),)
    assert np.array_equal(gi, ref.greedy_indices())
    for b in range(B):
        x, u = X[b], U[b]
        qv = l.q_value(x, u)
        assert isinstance(qv, float)
        assert abs(qv - ref.q_value(x, u)) < TOL, (case, b)
        gc = l.greedy_contribution(x)
        assert gc.shape == (M,)
        np.testing.assert_allclose(gc, ref.greedy_contribution(x), rtol=0, atol=TOL, err_msg=repr(case))
        ga = l.greedy_action(x)
        assert ga.shape == (m,)
        np.testing.assert_allclose(ga, ref.greedy_action(x), rtol=0, atol=1e-11, err_msg=repr(case))
        mq = l.max_q(x)
        assert isinstance(mq, float)
        assert abs(mq - ref.max_q(x)) < TOL, (case, b)
        assert q_b[b] == qv and mq_b[b] == mq
        assert np.array_equal(gc_b[b], gc) and np.array_equal(ga_b[b], ga)


def test_methods_match_reference(case, kind):
    l, ref = make(case, kind)
    Q = case.random_q()
    l.q = Q
    ref.q = Q.copy()
    assert np.array_equal(l.q, Q)
    assert_methods_match(l, ref, case, case.states(12), case.actions(12))


def test_methods_with_ties_match_reference(case, kind):
    l, ref = make(case, kind)
    # all zero: every argmax is action 0
    assert np.array_equal(l.q, np.zeros((len(case.rg), len(case.ra))))
    X = case.states(6)
    assert np.array_equal(l.greedy_indices(), np.zeros(len(case.rg), dtype=np.int64))
    np.testing.assert_allclose(l.greedy_action(X), np.tile(case.ra.vertices[0], (6, 1)), atol=TOL)
    assert_methods_match(l, ref, case, X, case.actions(6))
    # many ties
    Q = case.rng.integers(0, 3, size=(len(case.rg), len(case.ra))).astype(np.float64)
    l.q = Q
    ref.q = Q.copy()
    assert_methods_match(l, ref, case, case.states(8), case.actions(8))


def test_update_matches_reference(case, kind):
    rng = case.rng
    alpha = float(rng.uniform(0.05, 1.0))
    gamma = float(rng.uniform(0.0, 0.99))
    l, ref = make(case, kind, alpha=alpha, gamma=gamma)
    Q = case.random_q()
    l.q = Q
    ref.q = Q.copy()
    X, U, R, Xn, T = case.transitions(20)
    for b in range(20):
        td = l.update(X[b], U[b], R[b], Xn[b], terminal=bool(T[b]))
        assert isinstance(td, float)
        td_ref = ref.update(X[b], U[b], R[b], Xn[b], terminal=bool(T[b]))
        assert abs(td - td_ref) < 1e-11, (case, b)
        np.testing.assert_allclose(l.q, ref.q, rtol=0, atol=1e-11, err_msg=f"{case} step {b}")
    # default terminal=False
    td = l.update(X[0], U[0], R[0], Xn[0])
    assert abs(td - ref.update(X[0], U[0], R[0], Xn[0], False)) < 1e-11
    np.testing.assert_allclose(l.q, ref.q, rtol=0, atol=1e-11)
    assert_methods_match(l, ref, case, case.states(5), case.actions(5))


def test_terminal_bootstraps_nothing(kind):
    l = small_learner(kind, alpha=0.5, gamma=0.9)
    Q = np.full((len(l.state_grid), len(l.action_grid)), 10.0)
    l.q = Q
    x, u = np.array([1.0, 1.0]), np.array([0.0])  # a vertex pair: (5 * ... ) exact
    i = l.state_grid.nearest(x)
    j = l.action_grid.nearest(u)
    td = l.update(x, u, 1.0, x, terminal=True)
    assert td == pytest.approx(1.0 - 10.0, abs=TOL)
    assert l.q[i, j] == pytest.approx(10.0 + 0.5 * (1.0 - 10.0), abs=TOL)
    td = l.update(x, u, 1.0, x, terminal=False)
    assert td == pytest.approx(1.0 + 0.9 * 10.0 - 5.5, abs=TOL)


def test_continuous_vertex_pair_updates_only_that_entry():
    g, ga = small_grids()
    l = cvq.ContinuousQ(g, ga, alpha=0.2, gamma=0.9)
    l.update(g.vertices[7], ga.vertices[2], 1.0, g.vertices[3])
    expect = np.zeros((len(g), len(ga)))
    expect[7, 2] = 0.2
    np.testing.assert_allclose(l.q, expect, atol=TOL)
    assert l.q_value(g.vertices[7], ga.vertices[2]) == pytest.approx(0.2, abs=TOL)


def test_update_batch_equals_loop(case, kind):
    a, _ = make(case, kind, alpha=0.3, gamma=0.8)
    b, _ = make(case, kind, alpha=0.3, gamma=0.8)
    Q = case.random_q()
    a.q = Q
    b.q = Q
    X, U, R, Xn, T = case.transitions(40)
    tds = np.array([a.update(X[k], U[k], R[k], Xn[k], terminal=bool(T[k])) for k in range(40)])
    tdb = b.update_batch(X, U, R, Xn, T)
    assert isinstance(tdb, np.ndarray) and tdb.dtype == np.float64 and tdb.shape == (40,)
    np.testing.assert_array_equal(tdb, tds)
    np.testing.assert_array_equal(b.q, a.q)
    # terminal=None means no terminal transitions
    c, _ = make(case, kind)
    d, _ = make(case, kind)
    c.q = Q
    d.q = Q
    np.testing.assert_array_equal(c.update_batch(X, U, R, Xn), d.update_batch(X, U, R, Xn, np.zeros(40, bool)))
    np.testing.assert_array_equal(c.q, d.q)


def test_update_batch_matches_reference(case, kind):
    l, ref = make(case, kind, alpha=0.25, gamma=0.85)
    X, U, R, Xn, T = case.transitions(15)
    td = l.update_batch(X, U, R, Xn, T)
    td_ref = [ref.update(X[k], U[k], R[k], Xn[k], bool(T[k])) for k in range(15)]
    np.testing.assert_allclose(td, td_ref, rtol=0, atol=1e-11)
    np.testing.assert_allclose(l.q, ref.q, rtol=0, atol=1e-11)


def test_fit_in_order_is_repeated_update_batch(case, kind):
    a, _ = make(case, kind)
    b, _ = make(case, kind)
    X, U, R, Xn, T = case.transitions(30)
    out = a.fit(X, U, R, Xn, T, epochs=3)
    assert isinstance(out, np.ndarray) and out.shape == (3,) and out.dtype == np.float64
    expect = [np.mean(np.abs(b.update_batch(X, U, R, Xn, T))) for _ in range(3)]
    np.testing.assert_allclose(out, expect, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(a.q, b.q)
    # defaults: epochs=1, terminal=None, shuffle=None
    c, _ = make(case, kind)
    d, _ = make(case, kind)
    out = c.fit(X, U, R, Xn)
    assert out.shape == (1,)
    np.testing.assert_allclose(out, [np.mean(np.abs(d.update_batch(X, U, R, Xn)))], rtol=1e-12)
    np.testing.assert_array_equal(c.q, d.q)


def test_fit_shuffle_is_reproducible(case, kind):
    X, U, R, Xn, T = case.transitions(30)
    runs = []
    for _ in range(2):
        l, _ = make(case, kind)
        out = l.fit(X, U, R, Xn, T, epochs=4, shuffle=123)
        runs.append((out, l.q))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    assert runs[0][0].shape == (4,) and np.all(runs[0][0] >= 0)


def test_fit_shuffle_permutes():
    # order-dependent data: some seed must give a different result from the in-order replay
    case = Case(99, 2, 1, "even")
    X, U, R, Xn, T = case.transitions(40)
    base = cvq.ContinuousQ(case.g, case.ga)
    base.fit(X, U, R, Xn, T, epochs=2)
    differs = 0
    for seed in range(4):
        l = cvq.ContinuousQ(case.g, case.ga)
        l.fit(X, U, R, Xn, T, epochs=2, shuffle=seed)
        differs += not np.array_equal(l.q, base.q)
    assert differs >= 3


def test_fit_shuffle_on_order_free_data_equals_in_order(kind):
    # terminal transitions at distinct vertex pairs: each touches only its own Q_ij
    g, ga = small_grids()
    rng = np.random.default_rng(5)
    pairs = rng.permutation(len(g) * len(ga))[:20]
    X = g.vertices[pairs // len(ga)]
    U = ga.vertices[pairs % len(ga)]
    R = rng.normal(size=20)
    T = np.ones(20, dtype=bool)
    a = LEARNERS[kind][0](g, ga)
    b = LEARNERS[kind][0](g, ga)
    out_a = a.fit(X, U, R, X, T, epochs=3)
    out_b = b.fit(X, U, R, X, T, epochs=3, shuffle=7)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-14)
    np.testing.assert_allclose(out_a, out_b, rtol=1e-12)


def test_greedy_at_vertex_is_its_best_action(case, kind):
    l, _ = make(case, kind)
    l.q = case.random_q()
    best = l.greedy_indices()
    V = case.g.vertices
    np.testing.assert_allclose(l.greedy_action(V), case.ga.vertices[best], rtol=0, atol=1e-12)
    np.testing.assert_allclose(l.max_q(V), l.q[np.arange(len(V)), best], rtol=0, atol=TOL)


def test_q_is_assignable_and_shape_checked(kind):
    l = small_learner(kind)
    N, M = len(l.state_grid), len(l.action_grid)
    assert l.q.shape == (N, M) and l.q.dtype == np.float64
    Q = np.arange(N * M, dtype=np.float64).reshape(N, M)
    l.q = Q
    assert np.array_equal(l.q, Q)
    for bad in (np.zeros((N, M + 1)), np.zeros((N + 1, M)), np.zeros(N * M), np.zeros((N, M, 1)), np.zeros((M, N))):
        with pytest.raises(ValueError):
            l.q = bad
        assert np.array_equal(l.q, Q)
    # other dtypes and layouts accepted
    l.q = Q.astype(np.float32)
    assert np.array_equal(l.q, Q)
    l.q = Q.astype(np.int64)
    assert np.array_equal(l.q, Q)
    l.q = Q.tolist()
    assert np.array_equal(l.q, Q)
    big = np.zeros((N, 2 * M))
    big[:, ::2] = Q
    l.q = big[:, ::2]
    assert np.array_equal(l.q, Q)
    l.q = np.asfortranarray(Q)
    assert np.array_equal(l.q, Q)


def test_learner_attributes(case, kind):
    cls = LEARNERS[kind][0]
    l = cls(case.g, case.ga, alpha=0.3, gamma=0.5)
    assert l.alpha == 0.3 and l.gamma == 0.5
    assert isinstance(l.state_grid, cvq.Grid) and isinstance(l.action_grid, cvq.Grid)
    assert l.state_grid.shape == case.g.shape and l.action_grid.shape == case.ga.shape
    assert np.array_equal(l.state_grid.vertices, case.g.vertices)
    d = cls(case.g, case.ga)
    assert d.alpha == 0.2 and d.gamma == 0.9
    # bounds are inclusive where the paper allows: alpha = 1, gamma = 0
    e = cls(case.g, case.ga, alpha=1.0, gamma=0.0)
    assert e.alpha == 1.0 and e.gamma == 0.0


# --------------------------------------------------------------------------------------------
# bad input: ValueError (TypeError for wrong types), and nothing learned is lost

BAD_GRIDS = {
    "num<2": lambda: cvq.Grid([0.0], [1.0], [1]),
    "num=0": lambda: cvq.Grid([0.0, 0.0], [1.0, 1.0], [3, 0]),
    "low==high": lambda: cvq.Grid([0.0, 1.0], [1.0, 1.0], [3, 3]),
    "low>high": lambda: cvq.Grid([2.0], [1.0], [3]),
    "len mismatch high": lambda: cvq.Grid([0.0, 0.0], [1.0], [3, 3]),
    "len mismatch num": lambda: cvq.Grid([0.0, 0.0], [1.0, 1.0], [3]),
    "no axes": lambda: cvq.Grid([], [], []),
    "nan low": lambda: cvq.Grid([np.nan], [1.0], [3]),
    "inf high": lambda: cvq.Grid([0.0], [np.inf], [3]),
    "-inf low": lambda: cvq.Grid([-np.inf], [0.0], [3]),
    "2-d low": lambda: cvq.Grid([[0.0]], [[1.0]], [3]),
    "unsorted": lambda: cvq.Grid.from_points([[0.0, 2.0, 1.0]]),
    "duplicate": lambda: cvq.Grid.from_points([[0.0, 1.0, 1.0, 2.0]]),
    "decreasing": lambda: cvq.Grid.from_points([[0.0, 1.0], [3.0, 2.0]]),
    "one point": lambda: cvq.Grid.from_points([[0.0, 1.0], [3.0]]),
    "empty axis": lambda: cvq.Grid.from_points([[0.0, 1.0], []]),
    "no axes (points)": lambda: cvq.Grid.from_points([]),
    "nan point": lambda: cvq.Grid.from_points([[0.0, np.nan, 2.0]]),
    "inf point": lambda: cvq.Grid.from_points([[0.0, 1.0, np.inf]]),
}


@pytest.mark.parametrize("name", sorted(BAD_GRIDS))
def test_bad_grid_raises_value_error(name):
    with pytest.raises(ValueError):
        BAD_GRIDS[name]()


@pytest.mark.parametrize("bad", ["abc", None, object()])
def test_grid_wrong_types(bad):
    with pytest.raises((TypeError, ValueError)):
        cvq.Grid(bad, [1.0], [3])
    with pytest.raises((TypeError, ValueError)):
        cvq.Grid.from_points(bad)


def test_grid_bad_inputs():
    g = cvq.Grid([0.0, 0.0], [1.0, 1.0], [3, 3])
    for method in (g.weights, g.dense_weights, g.nearest):
        for bad in ([0.5], [0.5, 0.5, 0.5], [[0.5, 0.5, 0.5]], [0.5, np.nan], [np.inf, 0.5],
                    [[0.1, 0.2], [0.3, np.nan]], np.zeros((2, 2, 2)), np.zeros((3, 1))):
            with pytest.raises(ValueError):
                method(bad)
        with pytest.raises((TypeError, ValueError)):
            method("ab")


def test_bad_hyperparameters():
    g, ga = small_grids()
    for cls in (cvq.ContinuousQ, cvq.TabularQ):
        for alpha in (0.0, -0.1, 1.0001, 2.0, np.nan, np.inf):
            with pytest.raises(ValueError):
                cls(g, ga, alpha=alpha)
        for gamma in (1.0, 1.5, -0.01, np.nan, -np.inf):
            with pytest.raises(ValueError):
                cls(g, ga, gamma=gamma)
        with pytest.raises(TypeError):
            cls("grid", ga)
        with pytest.raises(TypeError):
            cls(g, [[0.0, 1.0]])


def _trained(kind):
    l = small_learner(kind)
    rng = np.random.default_rng(0)
    X = rng.uniform(0, 4, (30, 2))
    U = rng.uniform(-1, 1, (30, 1))
    l.update_batch(X, U, rng.normal(size=30), rng.uniform(0, 4, (30, 2)))
    return l


GOOD = dict(x=[1.0, 1.0], u=[0.5], r=1.0, xn=[2.0, 1.5])
BAD_UPDATES = {
    "x short": dict(x=[1.0]),
    "x long": dict(x=[1.0, 1.0, 1.0]),
    "x 2-d": dict(x=[[1.0, 1.0]]),
    "u long": dict(u=[0.5, 0.5]),
    "u empty": dict(u=[]),
    "xn short": dict(xn=[1.0]),
    "x nan": dict(x=[np.nan, 1.0]),
    "x inf": dict(x=[1.0, np.inf]),
    "u nan": dict(u=[np.nan]),
    "r nan": dict(r=np.nan),
    "r inf": dict(r=np.inf),
    "xn nan": dict(xn=[1.0, np.nan]),
    "xn -inf": dict(xn=[-np.inf, 1.0]),
}


@pytest.mark.parametrize("name", sorted(BAD_UPDATES))
def test_bad_update_raises_and_keeps_q(kind, name):
    l = _trained(kind)
    before = l.q.copy()
    a = {**GOOD, **BAD_UPDATES[name]}
    with pytest.raises(ValueError):
        l.update(a["x"], a["u"], a["r"], a["xn"])
    assert np.array_equal(l.q, before)
    # a non-finite value in the last row of a batch: the whole batch is rejected before
    # anything is applied (shape errors in batches: test_bad_batches_raise_and_keep_q)
    if "nan" in name or "inf" in name:
        X, U, R, Xn = ([GOOD[k]] * 3 + [a[k]] for k in ("x", "u", "r", "xn"))
        with pytest.raises(ValueError):
            l.update_batch(X, U, R, Xn)
        assert np.array_equal(l.q, before)
        with pytest.raises(ValueError):
            l.fit(X, U, R, Xn, epochs=2)
        assert np.array_equal(l.q, before)


def test_bad_batches_raise_and_keep_q(kind):
    l = _trained(kind)
    before = l.q.copy()
    rng = np.random.default_rng(1)
    X, U, R, Xn = rng.uniform(0, 4, (5, 2)), rng.uniform(-1, 1, (5, 1)), rng.normal(size=5), rng.uniform(0, 4, (5, 2))
    T = np.zeros(5, dtype=bool)
    Xnan = X.copy()
    Xnan[4, 1] = np.nan
    Rinf = R.copy()
    Rinf[3] = np.inf
    Unan = U.copy()
    Unan[2, 0] = np.nan
    Xninf = Xn.copy()
    Xninf[0, 0] = -np.inf
    bad = [
        (X[:4], U, R, Xn, T),
        (X, U[:4], R, Xn, T),
        (X, U, R[:4], Xn, T),
        (X, U, R, Xn[:4], T),
        (X, U, R, Xn, T[:4]),
        (X[:, :1], U, R, Xn, T),
        (X, np.zeros((5, 2)), R, Xn, T),
        (X, U, R.reshape(5, 1, 1), Xn, T),
        (X.reshape(5, 2, 1), U, R, Xn, T),
        (Xnan, U, R, Xn, T),
        (X, Unan, R, Xn, T),
        (X, U, Rinf, Xn, T),
        (X, U, R, Xninf, T),
    ]
    for args in bad:
        with pytest.raises(ValueError):
            l.update_batch(*args)
        assert np.array_equal(l.q, before)
        with pytest.raises(ValueError):
            l.fit(*args, epochs=2)
        assert np.array_equal(l.q, before)
    for epochs in (-1,):
        with pytest.raises((ValueError, OverflowError)):
            l.fit(X, U, R, Xn, T, epochs=epochs)
        assert np.array_equal(l.q, before)
    with pytest.raises((ValueError, TypeError)):
        l.fit(X, U, R, Xn, T, shuffle="yes")
    assert np.array_equal(l.q, before)
    # query methods reject bad shapes and non-finite values too
    for call in (
        lambda: l.q_value([1.0], [0.5]),
        lambda: l.q_value([1.0, 1.0], [0.5, 0.5]),
        lambda: l.q_value([np.nan, 1.0], [0.5]),
        lambda: l.q_value(X, U[:4]),
        lambda: l.greedy_action([1.0, 2.0, 3.0]),
        lambda: l.greedy_action([1.0, np.nan]),
        lambda: l.greedy_contribution([np.inf, 1.0]),
        lambda: l.max_q([1.0]),
        lambda: l.max_q(Xnan),
    ):
        with pytest.raises(ValueError):
            call()
    assert np.array_equal(l.q, before)


# --------------------------------------------------------------------------------------------
# accepted input kinds

def test_grid_accepts_ints_lists_float32_noncontiguous():
    a = cvq.Grid([0, 0], [4, 2], [5, 3])
    b = cvq.Grid(np.array([0.0, 0.0]), np.array([4.0, 2.0]), np.array([5, 3]))
    c = cvq.Grid(np.array([0, 0], np.float32), np.array([4, 2], np.float32), (5, 3))
    d = cvq.Grid(np.array([0.0, 9, 0.0])[::2], np.array([4.0, 9, 2.0])[::2], np.array([5, 9, 3])[::2])
    for g in (b, c, d):
        assert g.shape == a.shape and np.array_equal(g.vertices, a.vertices)
    e = cvq.Grid.from_points([[0, 1, 3], np.array([0.0, 0.5], np.float32), np.array([0.0, 9.0, 1.0, 9.0, 2.0])[::2]])
    assert e.shape == (3, 2, 3)
    assert np.array_equal(e.points[0], [0.0, 1.0, 3.0]) and np.array_equal(e.points[2], [0.0, 1.0, 2.0])
    assert np.array_equal(e.points[1], [0.0, 0.5])
    X = np.array([[0.3, 1.7, 9.0], [2.2, 0.4, 9.0], [3, 1, 9.0]])
    ref = a.dense_weights(np.ascontiguousarray(X[:, :2]))
    for Xk in (X[:, :2], X[:, :2].astype(np.float32).astype(np.float64), X[:, :2].tolist(), np.asfortranarray(X[:, :2])):
        np.testing.assert_allclose(a.dense_weights(Xk), a.dense_weights(np.asarray(Xk, dtype=np.float64)), atol=0)
    np.testing.assert_array_equal(a.dense_weights(X[:, :2]), ref)
    f32 = X[:, :2].astype(np.float32)
    np.testing.assert_array_equal(a.dense_weights(f32), a.dense_weights(f32.astype(np.float64)))
    np.testing.assert_array_equal(a.dense_weights([3, 1]), a.dense_weights([3.0, 1.0]))
    np.testing.assert_array_equal(a.nearest(np.array([3, 1], np.int32)), a.nearest([3.0, 1.0]))
    idx, w = a.weights(X.T[:2].T)  # a transposed view
    idx2, w2 = a.weights(np.ascontiguousarray(X[:, :2]))
    assert np.array_equal(idx, idx2) and np.array_equal(w, w2)


def test_big_batches_of_any_layout_equal_c_order(kind):
    """Batches of DETACH_AT rows and more are copied before the interpreter is released:
    Fortran order, strides and transposes must come out as their C-order values."""
    rng = np.random.default_rng(11)
    n = 600
    X = np.asfortranarray(rng.uniform(0, 4, (n, 2)))
    U = rng.uniform(-1, 1, (n, 3))[:, 1:2]
    R = rng.normal(size=2 * n)[::2]
    Xn = np.ascontiguousarray(rng.uniform(0, 4, (2, n))).T  # a transposed view
    T = rng.uniform(size=n) < 0.1
    plain = [np.ascontiguousarray(v) for v in (X, U, R, Xn)]
    for call in ("update_batch", "fit"):
        a, b = small_learner(kind), small_learner(kind)
        ta = getattr(a, call)(X, U, R, Xn, T)
        tb = getattr(b, call)(*plain, T)
        assert np.array_equal(ta, tb) and np.array_equal(a.q, b.q), call
    for query in ("greedy_action", "max_q", "greedy_contribution"):
        assert np.array_equal(getattr(a, query)(X), getattr(a, query)(plain[0])), query
    assert np.array_equal(a.q_value(X, U), a.q_value(plain[0], plain[1]))


def test_rejections_name_the_argument():
    """Every check of the core raises cvq.ArgumentError, a ValueError that carries the name."""
    g, ga = small_grids()
    cases = {"num": lambda: cvq.Grid([0.0], [1.0], [1]), "alpha": lambda: cvq.ContinuousQ(g, ga, alpha=2.0),
             "x": lambda: cvq.TabularQ(g, ga).max_q([1.0, np.nan]),
             "timeout": lambda: cvq.UpdateTiming(g, timeout=0), "q": lambda: setattr(cvq.ContinuousQ(g, ga), "q", [1.0])}
    for arg, call in cases.items():
        with pytest.raises(cvq._core.ArgumentError) as e:
            call()
        assert isinstance(e.value, ValueError) and e.value.arg == arg and str(e.value).startswith(arg + ":")


def test_learner_accepts_ints_lists_float32_noncontiguous(kind):
    rng = np.random.default_rng(3)
    X = rng.uniform(0, 4, (6, 4))[:, ::2]  # non-contiguous (6, 2)
    U = rng.uniform(-1, 1, (6, 3))[:, 1:2]
    R = rng.normal(size=12)[::2]
    Xn = np.asfortranarray(rng.uniform(0, 4, (6, 2)))
    T = np.array([0, 1, 0, 0, 1, 0], dtype=bool)
    a = small_learner(kind)
    b = small_learner(kind)
    c = small_learner(kind)
    ta = a.update_batch(X, U, R, Xn, T)
    tb = b.update_batch(*(np.ascontiguousarray(v) for v in (X, U, R, Xn)), T)
    assert np.array_equal(ta, tb) and np.array_equal(a.q, b.q)
    tc = c.update_batch(X.tolist(), U.tolist(), R.tolist(), Xn.tolist(), T.tolist())
    assert np.array_equal(ta, tc) and np.array_equal(a.q, c.q)
    # float32 and ints: same as their float64 values
    d = small_learner(kind)
    e = small_learner(kind)
    X32, U32 = X.astype(np.float32), U.astype(np.float32)
    d.update_batch(X32, U32, R.astype(np.float32), Xn.astype(np.float32), T)
    e.update_batch(X32.astype(float), U32.astype(float), R.astype(np.float32).astype(float), Xn.astype(np.float32).astype(float), T)
    assert np.array_equal(d.q, e.q)
    f = small_learner(kind)
    g = small_learner(kind)
    tf = f.update([1, 2], [0], 1, [3, 1], terminal=False)
    tg = g.update([1.0, 2.0], [0.0], 1.0, [3.0, 1.0], terminal=False)
    assert tf == tg and np.array_equal(f.q, g.q)
    f.update(np.array([1, 2], np.int64), np.array([0], np.int32), np.float32(0.5), (3, 1), terminal=np.bool_(True))
    g.update([1.0, 2.0], [0.0], 0.5, [3.0, 1.0], terminal=True)
    assert np.array_equal(f.q, g.q)
    # queries
    assert f.q_value([1, 2], [0]) == f.q_value([1.0, 2.0], [0.0])
    assert np.array_equal(f.greedy_action(X), f.greedy_action(np.ascontiguousarray(X)))
    assert np.array_equal(f.max_q(X32), f.max_q(X32.astype(float)))
    assert np.array_equal(f.q_value(X, U), f.q_value(X.tolist(), U.tolist()))
    assert np.array_equal(f.greedy_contribution(X.tolist()), f.greedy_contribution(np.ascontiguousarray(X)))


# --------------------------------------------------------------------------------------------
# persistence

def _assert_same_learner(a, b):
    assert type(a) is type(b)
    assert a.alpha == b.alpha and a.gamma == b.gamma
    for ga, gb in ((a.state_grid, b.state_grid), (a.action_grid, b.action_grid)):
        assert ga.shape == gb.shape
        for p, q in zip(ga.points, gb.points):
            assert np.array_equal(p, q)
        assert np.array_equal(ga.vertices, gb.vertices)
    assert np.array_equal(a.q, b.q)
    assert np.array_equal(a.greedy_indices(), b.greedy_indices())


def test_load_picks_the_class(tmp_path):
    g, ga = small_grids()
    c, t = cvq.ContinuousQ(g, ga), cvq.TabularQ(g, ga)
    cvq.save(c, str(tmp_path / "c.npz"))
    cvq.save(t, tmp_path / "t")  # the suffix is added
    assert type(cvq.load(str(tmp_path / "c.npz"))) is cvq.ContinuousQ
    assert type(cvq.load(str(tmp_path / "t.npz"))) is cvq.TabularQ


def test_load_wrong_class_is_an_error(tmp_path):
    g, ga = small_grids()
    cvq.save(cvq.TabularQ(g, ga), str(tmp_path / "t.npz"))
    cvq.save(cvq.ContinuousQ(g, ga), str(tmp_path / "c.npz"))
    with pytest.raises(ValueError):
        cvq.load(str(tmp_path / "t.npz"), cvq.ContinuousQ)
    with pytest.raises(ValueError):
        cvq.load(str(tmp_path / "c.npz"), cvq.TabularQ)
    # the same check, without a file
    with pytest.raises(ValueError, match="TabularQ"):
        cvq.ContinuousQ.from_state(cvq.TabularQ(g, ga).__getstate__())


def test_load_truncated_or_foreign_file(tmp_path, kind):
    cls = LEARNERS[kind][0]
    l = _trained(kind)
    good = tmp_path / "good.npz"
    cvq.save(l, str(good))
    data = good.read_bytes()
    files = {}
    for frac in (0.0, 0.1, 0.5, 0.9):
        p = tmp_path / f"trunc{frac}.npz"
        p.write_bytes(data[: int(len(data) * frac)])
        files[f"truncated {frac}"] = p
    p = tmp_path / "text.npz"
    p.write_text("this is not a cvq model\n")
    files["text"] = p
    p = tmp_path / "foreign.npz"
    np.savez(p, a=np.arange(3), b=np.zeros((2, 2)))
    files["foreign npz"] = p
    p = tmp_path / "plain.npy"
    np.save(p, np.arange(5))
    files["npy"] = p
    # a model file with one array corrupted (wrong q shape)
    with np.load(good, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    qkeys = [k for k, v in arrays.items() if v.ndim == 2 and v.shape == l.q.shape]
    if qkeys:
        bad = dict(arrays)
        bad[qkeys[0]] = np.zeros((3, 3))
        p = tmp_path / "badq.npz"
        np.savez(p, **bad)
        files["bad q shape"] = p
    for name, p in files.items():
        for loader in (lambda p: cvq.load(p, cls), cvq.load):
            with pytest.raises((ValueError, OSError)):
                loader(str(p))
    with pytest.raises(OSError):
        cvq.load(str(tmp_path / "missing.npz"), cls)


def test_load_corrupted_fields_is_a_clear_error(tmp_path):
    # a cvq file whose fields were damaged: every loader raises ValueError (or OSError),
    # never a stray TypeError / KeyError
    l = _trained("continuous")
    good = tmp_path / "good.npz"
    cvq.save(l, str(good))
    with np.load(good, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    wrong = []
    for key in arrays:
        for label, value in (("missing", None), ("3-d", np.zeros((2, 2, 2))), ("text", np.array(["x", "y"]))):
            bad = dict(arrays)
            if value is None:
                del bad[key]
            else:
                bad[key] = value
            p = tmp_path / f"{label}_{key}.npz"
            np.savez(p, **bad)
            try:
                cvq.load(str(p))
            except (ValueError, OSError):
                continue
            except Exception as e:
                wrong.append(f"{label} {key}: {type(e).__name__}: {e}")
                continue
            if label == "missing" and key.endswith("_interpolation"):
                continue  # files written before 0.3 have none: multilinear
            if label == "missing" or key not in ("state_uniform", "action_uniform"):
                wrong.append(f"{label} {key}: loaded without error")
    assert not wrong, "\n".join(wrong)


def test_save_unwritable_path(tmp_path, kind):
    l = _trained(kind)
    (tmp_path / "a_file").write_text("")
    with pytest.raises(OSError):
        cvq.save(l, str(tmp_path / "a_file" / "m.npz"))  # a parent that is a file
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]  # no temporary file left


def test_save_creates_parent_folders_with_the_umask_mode(tmp_path, kind):
    l = _trained(kind)
    old = os.umask(0o022)
    try:
        path = cvq.save(l, tmp_path / "new" / "sub" / "m.npz")
    finally:
        os.umask(old)
    assert path == tmp_path / "new" / "sub" / "m.npz"
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o644  # readable by a colleague, as open() would
    _assert_same_learner(l, cvq.load(path))


def test_pickle_and_deepcopy(kind):
    l = _trained(kind)
    for clone in (pickle.loads(pickle.dumps(l)), copy.deepcopy(l), copy.copy(l)):
        _assert_same_learner(l, clone)
    p = pickle.loads(pickle.dumps(l, protocol=pickle.HIGHEST_PROTOCOL))
    _assert_same_learner(l, p)
    # independent: updating the copy leaves the original alone, and both learn identically
    d = copy.deepcopy(l)
    before = l.q.copy()
    d.update([1.0, 1.0], [0.5], 3.0, [2.0, 2.0])
    assert np.array_equal(l.q, before) and not np.array_equal(d.q, before)
    l.update([1.0, 1.0], [0.5], 3.0, [2.0, 2.0])
    assert np.array_equal(l.q, d.q)


def test_grid_repr_is_compact_and_display_only():
    g = cvq.Grid(np.array([-1.2, 0.0], np.float32), np.array([1.2, 256.0], np.float32), [5, 9])
    assert repr(g) == "Grid(low=[-1.2, 0], high=[1.2, 256], num=[5, 9])"
    assert g.low[0] == np.float64(np.float32(-1.2))  # the stored value is what was given
    p = cvq.Grid.from_points([np.array([0.1, 0.7, 3e-7], np.float32)[[2, 0, 1]], [1.0, 123456789.0]])
    assert repr(p) == "Grid.from_points([[3e-07, 0.1, 0.7], [1, 1.23457e+08]])"


def test_grid_pickle_and_deepcopy():
    for g in (cvq.Grid([0.0, -1.0], [1.0, 1.0], [3, 4]), cvq.Grid.from_points([[0.0, 0.1, 2.0]])):
        for h in (pickle.loads(pickle.dumps(g)), copy.deepcopy(g)):
            assert h.shape == g.shape and np.array_equal(h.vertices, g.vertices)


# --------------------------------------------------------------------------------------------
# threads

def _paper_learner(kind):
    return LEARNERS[kind][0](cvq.Grid([0, 0], [256, 220], [9, 9]), cvq.Grid([-1, -1], [1, 1], [5, 5]))


def _paper_data(seed, n):
    rng = np.random.default_rng(seed)
    X = rng.uniform([0, 0], [256, 220], (n, 2))
    U = rng.uniform(-1, 1, (n, 2))
    R = (rng.uniform(size=n) < 0.05).astype(float)
    Xn = np.clip(X + rng.normal(0, 10, (n, 2)), [0, 0], [256, 220])
    T = R > 0
    return X, U, R, Xn, T


def test_two_threads_two_learners_equal_serial(kind):
    data = [_paper_data(1, 60_000), _paper_data(2, 60_000)]
    serial = [_paper_learner(kind) for _ in (0, 1)]
    tds_serial = [l.update_batch(*d) for l, d in zip(serial, data)]
    for _ in range(2):
        par = [_paper_learner(kind) for _ in (0, 1)]
        out = [None, None]
        errors = []

        def work(k):
            try:
                out[k] = par[k].update_batch(*data[k])
                par[k].update_batch(*data[k])
            except Exception as e:  # pragma: no cover - reported below
                errors.append(e)

        threads = [threading.Thread(target=work, args=(k,)) for k in (0, 1)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert not errors
        for k in (0, 1):
            assert np.array_equal(out[k], tds_serial[k])
    # the second pass in the threads: compare with a serial second pass
    for l, d in zip(serial, data):
        l.update_batch(*d)
    for k in (0, 1):
        assert np.array_equal(par[k].q, serial[k].q)


def test_reading_while_another_thread_updates(kind):
    l = _paper_learner(kind)
    data = _paper_data(3, 100_000)
    stop = threading.Event()
    errors, reads = [], []

    def reader():
        try:
            for _ in bounded(10_000_000, "the writer's end"):
                q = l.q
                assert q.shape == (81, 25) and np.all(np.isfinite(q))
                l.greedy_action([100.0, 100.0])
                l.max_q(np.array([[10.0, 20.0], [200.0, 100.0]]))
                l.greedy_indices()
                reads.append(1)
                if stop.is_set():
                    break
        except BaseException as e:  # pragma: no cover - reported below (the bound's failure too)
            errors.append(e)

    def writer():
        try:
            for _ in range(3):
                l.update_batch(*data)
        except Exception as e:  # pragma: no cover
            errors.append(e)

    r, w = threading.Thread(target=reader), threading.Thread(target=writer)
    r.start()
    w.start()
    w.join()
    stop.set()
    r.join()
    assert not errors, errors
    assert reads
    ref = _paper_learner(kind)
    for _ in range(3):
        ref.update_batch(*data)
    assert np.array_equal(ref.q, l.q)


# --------------------------------------------------------------------------------------------
# UpdateTiming (paper 3.3): the binding. The rule's cases are src/timing.rs's tests.

def test_update_timing_binding_steps_and_fire_times_agree():
    g = cvq.Grid([0.0, 0.0], [8.0, 8.0], [9, 9])
    t = cvq.UpdateTiming(g, timeout=30, hysteresis=0.01)
    assert (t.timeout, t.hysteresis) == (30, 0.01)
    t.reset([3.2, 4.1])
    assert t.dominant_vertex == 3 * 9 + 4 and t.reason is None
    fired = []
    for k in range(1, 100):
        if t.step(np.array([3.2, 4.1], np.float32)):  # any float array, or a list
            fired.append(k)
            assert t.reason == "timeout" and t.frames_since_update == 0
    assert fired == [30, 60, 90]
    ft = t.fire_times(np.tile([3.2, 4.1], (100, 1)))
    assert ft.dtype == np.int64 and ft.tolist() == [30, 60, 90]
    assert t.step([3.2, 4.1], terminal=True) and t.reason == "terminal"
    assert not t.step([3.2, 4.1]) and t.reason is None


def test_update_timing_arguments_and_pickling():
    g = cvq.Grid([0.0], [8.0], [9])
    for bad, arg in ((dict(timeout=0), "timeout"), (dict(hysteresis=-1.0), "hysteresis"),
                     (dict(hysteresis=float("nan")), "hysteresis")):
        with pytest.raises(cvq.ArgumentError, match=arg):
            cvq.UpdateTiming(g, **bad)
    t = cvq.UpdateTiming(g, timeout=5, hysteresis=0.0)
    with pytest.raises(ValueError, match="x"):
        t.reset([1.0, 2.0])
    with pytest.raises(ValueError):
        t.fire_times(np.zeros((4, 2)))
    for back in (pickle.loads(pickle.dumps(t)), copy.deepcopy(t)):
        assert (back.timeout, back.hysteresis, back.same_vertex) == (5, 0.0, False)


def test_update_timing_pickle_keeps_the_open_interval():
    t = cvq.UpdateTiming(cvq.Grid([0.0], [8.0], [9]), timeout=5, hysteresis=0.0)
    t.reset([3.0])
    t.step([3.0])
    # a pickle or a deep copy taken mid-interval goes on as the original does
    for twin in (pickle.loads(pickle.dumps(t)), copy.deepcopy(t)):
        original = copy.copy(t)
        assert twin.frames_since_update == 1
        assert [twin.step([3.0]) for _ in range(6)] == [original.step([3.0]) for _ in range(6)] \
            == [False, False, False, True, False, False]


def test_update_timing_damaged_state_is_refused_naming_the_key():
    t = cvq.UpdateTiming(cvq.Grid([0.0], [8.0], [9]), timeout=5, hysteresis=0.0)
    t.reset([3.0])
    t.step([3.0])
    state = t.__getstate__()
    assert cvq.UpdateTiming.from_state(state).__getstate__().keys() == state.keys()
    for key, value in (("frames_since_update", 5), ("frames_since_update", -1),
                       ("anchor_vertex", 9), ("running_max", float("nan")),
                       ("reason", "late"), ("armed", "yes"), ("timeout", 0)):
        with pytest.raises(ValueError, match=key):
            cvq.UpdateTiming.from_state({**state, key: value})
    with pytest.raises(ValueError, match="dominant_vertex: missing"):
        cvq.UpdateTiming.from_state({k: v for k, v in state.items() if k != "dominant_vertex"})
    with pytest.raises(cvq.ArgumentError, match="frames_since_update"):
        cvq.UpdateTiming.from_state({**state, "frames_since_update": 7})
    with pytest.raises(ValueError, match="state: expected the dict"):
        cvq.UpdateTiming.from_state([1, 2])
