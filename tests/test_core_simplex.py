"""Simplex interpolation (Kuhn triangulation) of cvq.Grid against the literal barycentric
implementation in tests/reference.py, and everything that takes a grid taking it too."""
from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

import cvq
from cvq import _core
from reference import RefContinuousQ, RefGrid, RefSimplexGrid, RefTabularQ

TOL = 1e-12
LEARNERS = {"continuous": (cvq.ContinuousQ, RefContinuousQ), "tabular": (cvq.TabularQ, RefTabularQ)}
CASES = [(n, kind) for n in (1, 2, 3, 4) for kind in ("even", "points")]


def simplex_grid(rng, n, kind, max_num=4):
    low = rng.uniform(-5, 5, n)
    if kind == "even":
        high = low + rng.uniform(0.5, 10, n)
        num = rng.integers(2, max_num + 1, n)
        ref = RefGrid.uniform(low, high, num)
        return cvq.Grid(low, high, num, interpolation="simplex"), RefSimplexGrid(ref.points)
    pts = [np.concatenate([[low[k]], low[k] + np.cumsum(rng.uniform(0.05, 3, int(rng.integers(1, max_num))))])
           for k in range(n)]
    return cvq.Grid.from_points(pts, interpolation="simplex"), RefSimplexGrid(pts)


def inputs(rng, ref, count):
    """Random points, some outside the box, some on vertices, some on faces (equal f)."""
    span = ref.high - ref.low
    x = rng.uniform(ref.low - 0.2 * span, ref.high + 0.2 * span, (count, ref.ndim))
    for b in range(count):
        p = rng.uniform()
        if p < 0.15:
            x[b] = ref.vertices[rng.integers(len(ref))]
        elif p < 0.3 and ref.ndim > 1:
            # two axes at the same local coordinate: a face shared by two simplices
            k = rng.permutation(ref.ndim)[:2]
            f = rng.uniform()
            for a in k:
                pts = ref.points[a]
                j = rng.integers(len(pts) - 1)
                x[b, a] = pts[j] + f * (pts[j + 1] - pts[j])
    return x


@pytest.fixture(params=range(len(CASES)), ids=[f"n{n}-{k}" for n, k in CASES])
def case(request):
    rng = np.random.default_rng(2000 + request.param)
    n, kind = CASES[request.param]
    g, ref = simplex_grid(rng, n, kind)
    return rng, g, ref


def test_weights_match_the_literal_barycentric_coordinates(case):
    rng, g, ref = case
    assert g.interpolation == "simplex" and not g.is_discrete
    X = inputs(rng, ref, 40)
    idx, w = g.weights(X)
    assert idx.shape == (40, g.ndim + 1) and w.shape == (40, g.ndim + 1)
    dense = g.dense_weights(X)
    for b, x in enumerate(X):
        want = ref.dense_weights(x)
        np.testing.assert_allclose(dense[b], want, rtol=0, atol=TOL)
        np.testing.assert_allclose(np.bincount(idx[b], w[b], len(g)), want, rtol=0, atol=TOL)
        assert g.nearest(x) == ref.nearest(x)


def test_identities(case):
    rng, g, ref = case
    X = inputs(rng, ref, 60)
    idx, w = g.weights(X)
    assert np.all(w >= 0)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, rtol=0, atol=TOL)  # eq. (4)
    # linear precision: the weights reproduce the clamped input
    np.testing.assert_allclose(np.einsum("bk,bkn->bn", w, g.vertices[idx]), ref.clamp(X), atol=1e-9)
    for i in range(len(g)):  # exact at vertices
        d = g.dense_weights(g.vertices[i])
        assert d[i] == 1.0 and np.count_nonzero(d) == 1


def test_simplex_is_cheaper_and_differs_from_multilinear_inside_a_cell():
    s = cvq.Grid([0, 0], [1, 1], 2, interpolation="simplex")
    m = cvq.Grid([0, 0], [1, 1], 2)
    x = [0.25, 0.75]
    np.testing.assert_allclose(s.dense_weights(x), [0.25, 0.5, 0.0, 0.25], atol=TOL)
    np.testing.assert_allclose(m.dense_weights(x), [0.1875, 0.5625, 0.0625, 0.1875], atol=TOL)
    assert s != m and hash(s) != hash(m)
    assert s == cvq.Grid.from_points([[0, 1], [0, 1]], interpolation="simplex")


@pytest.mark.parametrize("kind", sorted(LEARNERS))
def test_learners_on_simplex_grids_match_the_reference(case, kind):
    rng, g, ref = case
    ga, ra = simplex_grid(rng, 2, "even", 3) if kind == "continuous" else (cvq.Grid([-1], [1], [3]),
                                                                           RefGrid.uniform([-1], [1], [3]))
    cls, rcls = LEARNERS[kind]
    l, r = cls(g, ga, alpha=0.3, gamma=0.8), rcls(ref, ra, 0.3, 0.8)
    q = rng.normal(size=(len(g), len(ga)))
    l.q, r.q = q, q.copy()
    X, Xn = inputs(rng, ref, 12), inputs(rng, ref, 12)
    U = inputs(rng, ra, 12)
    R = rng.normal(size=12)
    T = rng.uniform(size=12) < 0.2
    for k in range(12):
        assert abs(l.q_value(X[k], U[k]) - r.q_value(X[k], U[k])) < 1e-11
        assert abs(l.max_q(X[k]) - r.max_q(X[k])) < 1e-11
        np.testing.assert_allclose(l.greedy_action(X[k]), r.greedy_action(X[k]), atol=1e-11)
        np.testing.assert_allclose(l.greedy_contribution(X[k]), r.greedy_contribution(X[k]), atol=1e-11)
    td = l.update_batch(X, U, R, Xn, T)
    td_ref = [r.update(X[k], U[k], R[k], Xn[k], bool(T[k])) for k in range(12)]
    np.testing.assert_allclose(td, td_ref, rtol=0, atol=1e-10)
    np.testing.assert_allclose(l.q, r.q, rtol=0, atol=1e-10)
    # the cached sweeps of fit equal update_batch on simplex grids too
    a, b = cls(g, ga), cls(g, ga)
    a.fit(X, U, R, Xn, T, epochs=3)
    for _ in range(3):
        b.update_batch(X, U, R, Xn, T)
    np.testing.assert_array_equal(a.q, b.q)


def test_state_persistence_pickle_and_old_states():
    g = cvq.Grid([0, 0, 0], [1, 2, 3], [3, 4, 2], interpolation="simplex")
    p = cvq.Grid.from_points([[0, 1, 5], [0, 2]], interpolation="simplex")
    for grid in (g, p):
        st = grid.__getstate__()
        assert st["interpolation"] == "simplex"
        for back in (cvq.Grid.from_state(st), pickle.loads(pickle.dumps(grid)), copy.deepcopy(grid)):
            assert back == grid and back.interpolation == "simplex" and back.is_uniform == grid.is_uniform
    old = g.__getstate__()
    del old["interpolation"]  # a state written before 0.3
    assert cvq.Grid.from_state(old).interpolation == "multilinear"
    bad = g.__getstate__()
    bad["interpolation"] = "cubic"
    with pytest.raises(ValueError, match="interpolation"):
        cvq.Grid.from_state(bad)
    assert repr(g) == 'Grid(low=[0, 0, 0], high=[1, 2, 3], num=[3, 4, 2], interpolation="simplex")'
    assert repr(p) == 'Grid.from_points([[0, 1, 5], [0, 2]], interpolation="simplex")'


@pytest.mark.parametrize("kind", sorted(LEARNERS))
def test_learner_pickle_keeps_the_interpolation(kind):
    g = cvq.Grid([0, 0], [1, 1], [4, 3], interpolation="simplex")
    ga = cvq.Grid([-1], [1], [3], interpolation="simplex")
    l = LEARNERS[kind][0](g, ga)
    l.q = np.random.default_rng(1).normal(size=l.q.shape)
    for back in (pickle.loads(pickle.dumps(l)), copy.deepcopy(l)):
        assert back.state_grid.interpolation == "simplex" and back.action_grid.interpolation == "simplex"
        np.testing.assert_array_equal(back.q, l.q)
        x = [0.3, 0.6]
        assert back.max_q(x) == l.max_q(x)


def test_bad_interpolation_is_an_argument_error():
    for make in (lambda: cvq.Grid([0], [1], [3], interpolation="cubic"),
                 lambda: cvq.Grid.from_points([[0, 1]], interpolation="linear")):
        with pytest.raises(cvq.ArgumentError) as e:
            make()
        assert e.value.arg == "interpolation"
    with pytest.raises(cvq.ArgumentError):
        cvq.Grid([0], [1], [3], interpolation="discrete")
    with pytest.raises(TypeError):
        cvq.Grid([0], [1], [3], interpolation=1)


def test_update_timing_watches_the_dominant_simplex_vertex():
    g = cvq.Grid([0, 0], [4, 4], [5, 5], interpolation="simplex")
    t = cvq.UpdateTiming(g, timeout=100, hysteresis=0.0)
    # a pass by vertex 12 = (2, 2): its simplex contribution rises, peaks, falls
    path = np.stack([np.linspace(1.2, 2.8, 17), np.linspace(1.3, 2.9, 17)], 1)
    w12 = g.dense_weights(path)[:, 12]
    assert [g.nearest(x) for x in path][3:13] == [12] * 10
    falls = int(np.argmax(np.diff(w12) < -1e-12)) + 1  # the first frame below the maximum
    assert list(t.fire_times(path)) == [falls]


def test_refinement_keeps_the_interpolation_and_transfers_by_eq5():
    g = cvq.Grid([0, 0], [1, 1], [5, 5], interpolation="simplex")
    rng = np.random.default_rng(3)
    actions = np.array([[-1.0], [1.0]])
    q = np.zeros((len(g), 2))
    q[g.vertices[:, 0] > 0.5, 1] = 1.0  # a switch between x0 = 0.5 and 0.75
    q[g.vertices[:, 0] <= 0.5, 0] = 1.0
    data = rng.uniform(0, 1, (400, 2))
    new, info = _core.refine_grid(g, q, actions, data, 1.0, 1, 1000)
    assert new.interpolation == "simplex" and len(new) > len(g)
    moved = _core.transfer_table(g, q, new)
    ref = RefSimplexGrid(g.points)
    for i in rng.integers(len(new), size=10):
        np.testing.assert_allclose(moved[i], ref.dense_weights(new.vertices[i]) @ q, atol=TOL)
    assert _core.cell_counts(g, data).sum() == 400
