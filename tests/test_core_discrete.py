"""Discrete action sets (cvq.Grid.discrete) in both learners against the literal implementation
in tests/reference.py: one-hot action contributions, the greedy action argmax_j sum_i w_i Q_ij."""
from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

import cvq
from cvq import _core
from reference import RefContinuousQ, RefDiscreteSet, RefGrid, RefSimplexGrid, RefTabularQ

LEARNERS = {"continuous": (cvq.ContinuousQ, RefContinuousQ), "tabular": (cvq.TabularQ, RefTabularQ)}
STATES = {
    "multilinear": (lambda: cvq.Grid([0, -1, 2], [1, 1, 5], [4, 3, 3]),
                    lambda: RefGrid.uniform([0, -1, 2], [1, 1, 5], [4, 3, 3])),
    "simplex": (lambda: cvq.Grid([0, -1, 2], [1, 1, 5], [4, 3, 3], interpolation="simplex"),
                lambda: RefSimplexGrid(RefGrid.uniform([0, -1, 2], [1, 1, 5], [4, 3, 3]).points)),
}


def make(kind, states="multilinear", k=4, alpha=0.3, gamma=0.8, seed=0):
    cls, rcls = LEARNERS[kind]
    g, rg = STATES[states][0](), STATES[states][1]()
    l, r = cls(g, cvq.Grid.discrete(k), alpha, gamma), rcls(rg, RefDiscreteSet(k), alpha, gamma)
    q = np.random.default_rng(seed).normal(size=(len(g), k))
    l.q, r.q = q, q.copy()
    return l, r


def points(rng, b):
    return rng.uniform([-0.2, -1.3, 1.5], [1.2, 1.3, 5.5], (b, 3))


def test_the_set_itself():
    s = cvq.Grid.discrete(3)
    assert (s.ndim, len(s), s.shape, s.interpolation, s.is_discrete) == (1, 3, (3,), "discrete", True)
    np.testing.assert_array_equal(s.points[0], [0, 1, 2])
    idx, w = s.weights([[2], [0]])
    np.testing.assert_array_equal(idx, [[2], [0]])
    np.testing.assert_array_equal(w, [[1.0], [1.0]])
    np.testing.assert_array_equal(s.dense_weights(1), [0, 1, 0])
    assert s.nearest(2) == 2
    assert repr(s) == "Grid.discrete(3)"
    assert s == cvq.Grid.discrete(3) and s != cvq.Grid.discrete(4) and s != cvq.Grid([0], [2], [3])
    assert len(cvq.Grid.discrete(1)) == 1
    for back in (pickle.loads(pickle.dumps(s)), copy.deepcopy(s), cvq.Grid.from_state(s.__getstate__())):
        assert back == s and back.is_discrete
    for bad in (0, -2):
        with pytest.raises(cvq.ArgumentError) as e:
            cvq.Grid.discrete(bad)
        assert e.value.arg == "n"
    for bad in (2.0, True, "3", None):
        with pytest.raises(TypeError):
            cvq.Grid.discrete(bad)
    with pytest.raises(cvq.ArgumentError) as e:
        s.weights(1.5)
    assert e.value.arg == "x"


@pytest.mark.parametrize("kind", sorted(LEARNERS))
@pytest.mark.parametrize("states", sorted(STATES))
def test_queries_and_updates_match_the_reference(kind, states):
    l, r = make(kind, states)
    rng = np.random.default_rng(5)
    X, Xn = points(rng, 25), points(rng, 25)
    U = rng.integers(0, 4, 25)
    R = rng.normal(size=25)
    T = rng.uniform(size=25) < 0.2
    for k in range(25):
        a = l.greedy_action(X[k])
        assert isinstance(a, np.ndarray) and a.shape == () and a.dtype == np.int64
        assert int(a) == int(r.greedy_action(X[k])[0])
        assert abs(l.max_q(X[k]) - r.max_q(X[k])) < 1e-12
        np.testing.assert_allclose(l.greedy_contribution(X[k]), r.greedy_contribution(X[k]), atol=1e-12)
        assert abs(l.q_value(X[k], int(U[k])) - r.q_value(X[k], U[k])) < 1e-12
    batch = l.greedy_action(X)
    assert batch.shape == (25,) and batch.dtype == np.int64
    np.testing.assert_array_equal(batch, [int(r.greedy_action(x)[0]) for x in X])
    np.testing.assert_allclose(l.q_value(X, U), [r.q_value(x, u) for x, u in zip(X, U)], atol=1e-12)
    td = l.update_batch(X, U, R, Xn, T)
    td_ref = [r.update(X[k], U[k], R[k], Xn[k], bool(T[k])) for k in range(25)]
    np.testing.assert_allclose(td, td_ref, rtol=0, atol=1e-11)
    np.testing.assert_allclose(l.q, r.q, rtol=0, atol=1e-11)
    one = l.update(X[0], int(U[0]), float(R[0]), Xn[0])
    assert abs(one - r.update(X[0], U[0], R[0], Xn[0])) < 1e-11


@pytest.mark.parametrize("kind", sorted(LEARNERS))
def test_fit_and_fit_until_stable_take_integer_actions(kind):
    rng = np.random.default_rng(8)
    X = points(rng, 300)
    U = rng.integers(0, 4, 300)
    R = (U == np.round(X[:, 0] * 3)).astype(float)  # the best action depends on the state
    Xn = points(rng, 300)
    a, _ = make(kind)
    b, _ = make(kind)
    a.fit(X, U, R, Xn, epochs=3)
    for _ in range(3):
        b.update_batch(X, U.astype(np.float64), R, Xn)
    np.testing.assert_array_equal(a.q, b.q)
    h = a.fit_until_stable(X, U, R, Xn, max_sweeps=50)
    assert h["sweeps"] >= 1 and len(h["td"]) == h["sweeps"]


@pytest.mark.parametrize("kind", sorted(LEARNERS))
def test_bad_action_indices_name_u_and_learn_nothing(kind):
    l, _ = make(kind)
    q = l.q.copy()
    x = [0.5, 0.0, 3.0]
    for bad in (1.5, -1, 4, np.nan):
        with pytest.raises(cvq.ArgumentError) as e:
            l.update(x, bad, 1.0, x)
        assert e.value.arg == "u"
        with pytest.raises(cvq.ArgumentError) as e:
            l.q_value(x, bad)
        assert e.value.arg == "u"
    X = np.array([x, x])
    for call in (l.update_batch, l.fit, l.fit_until_stable):
        with pytest.raises(cvq.ArgumentError) as e:
            call(X, np.array([0, 7]), np.zeros(2), X)
        assert e.value.arg == "u"
    np.testing.assert_array_equal(l.q, q)


def test_a_set_is_no_state_grid_and_cannot_be_refined():
    s, a = cvq.Grid.discrete(3), cvq.Grid([0], [1], [3])
    for call in (lambda: cvq.ContinuousQ(s, a), lambda: cvq.TabularQ(s, a), lambda: cvq.UpdateTiming(s),
                 lambda: _core.refine_grid(s, np.zeros((3, 1)), np.zeros((1, 1)), np.zeros((5, 1)), 1.0, 1, 10),
                 lambda: _core.cell_counts(s, np.zeros((5, 1))),
                 lambda: _core.discontinuities(s, np.zeros((3, 1)), np.zeros((1, 1))),
                 lambda: _core.transfer_table(s, np.zeros((3, 1)), s)):
        with pytest.raises(cvq.ArgumentError, match="discrete set"):
            call()


@pytest.mark.parametrize("kind", sorted(LEARNERS))
def test_pickling_and_a_damaged_state(kind):
    l, _ = make(kind, "simplex")
    x = [0.4, 0.2, 4.0]
    for back in (pickle.loads(pickle.dumps(l)), copy.deepcopy(l)):
        assert back.action_grid.is_discrete and back.state_grid.interpolation == "simplex"
        np.testing.assert_array_equal(back.q, l.q)
        assert int(back.greedy_action(x)) == int(l.greedy_action(x))
        assert back.greedy_action(x).dtype == np.int64
    st = l.__getstate__()
    st["action_axis_0"] = np.array([0.0, 1.0, 2.5, 3.0])
    with pytest.raises(ValueError, match="points"):
        type(l).from_state(st)
