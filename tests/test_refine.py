"""cvq.refinement (the authors' follow-up: discontinuity measure, state-space refinement, table
transfer) against literal numpy versions of its definitions, on synthetic 1-D, 2-D and 3-D
tasks whose optimal action switches sign across a plane, and with bad input."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

import cvq
from cvq import refinement
from reference import RefGrid, greedy_index

LEARNERS = (cvq.ContinuousQ, cvq.TabularQ)


def random_refinement(rng, ndim):
    """A random from_points grid and a refinement of it (extra breakpoints inside intervals)."""
    old, new = [], []
    for _ in range(ndim):
        pts = np.concatenate([[rng.uniform(-3, 0)], rng.uniform(0.1, 2.0, rng.integers(1, 5))]).cumsum()
        extra = pts[:-1] + rng.uniform(0.05, 0.95, len(pts) - 1) * np.diff(pts)
        old.append(pts)
        new.append(np.sort(np.concatenate([pts, rng.choice(extra, rng.integers(1, len(extra) + 1), replace=False)])))
    return old, new


def literal_measure(grid_points, q, actions):
    """The measure as docs/refinement.md defines it, with loops."""
    shape = tuple(len(p) for p in grid_points)
    best = np.array([greedy_index(row) for row in q])
    gap = np.array([row[b] - max(np.delete(row, b)) if len(row) > 1 else np.inf for row, b in zip(q, best)])
    span = actions.max(axis=0) - actions.min(axis=0)
    rows = []
    for k in range(len(shape)):
        for lower in range(len(q)):
            mi = np.unravel_index(lower, shape)
            if mi[k] == shape[k] - 1:
                continue
            upper = lower + int(np.prod(shape[k + 1:]))
            a, b = best[lower], best[upper]
            diff = np.where(span > 0, (actions[a] - actions[b]) / np.where(span > 0, span, 1), 0.0)
            ga, gb = q[lower, a] - q[lower, b], q[upper, b] - q[upper, a]
            cross = ga / (ga + gb) if ga + gb > 0 else 0.5
            rows.append((k, lower, upper, np.sqrt((diff ** 2).sum() / actions.shape[1]), cross))
    return best, gap, rows


@pytest.mark.parametrize("ndim", [1, 2, 3])
@pytest.mark.parametrize("seed", range(4))
def test_measure_matches_its_literal_definition(ndim, seed):
    rng = np.random.default_rng(seed)
    points, _ = random_refinement(rng, ndim)
    grid = cvq.Grid.from_points(points)
    agrid = cvq.Grid([-1, -2][: 1 + seed % 2], [1, 3][: 1 + seed % 2], [3, 4][: 1 + seed % 2])
    learner = cvq.ContinuousQ(grid, agrid)
    q = np.round(rng.normal(size=(len(grid), len(agrid))), 1)  # ties happen: lowest index wins
    learner.q = q
    d = refinement.discontinuities(learner)
    best, gap, rows = literal_measure(points, q, np.asarray(agrid.vertices).reshape(len(agrid), -1))
    np.testing.assert_array_equal(d.best, best)
    np.testing.assert_array_equal(d.best, learner.greedy_indices())
    np.testing.assert_allclose(d.gap, gap, rtol=0, atol=1e-12)
    got = list(zip(d.axis, d.lower, d.upper, d.distance, d.crossing))
    assert len(got) == len(rows)
    for g, r in zip(got, rows):
        assert g[:3] == r[:3]
        assert g[3] == pytest.approx(r[3], abs=1e-12) and g[4] == pytest.approx(r[4], abs=1e-12)
    assert ((0 <= d.distance) & (d.distance <= 1 + 1e-12)).all()


@pytest.mark.parametrize("cls", LEARNERS)
@pytest.mark.parametrize("ndim", [1, 2, 3])
def test_transfer_is_eq5_of_the_reference_and_exact_on_old_vertices(cls, ndim):
    rng = np.random.default_rng(10 + ndim)
    old, new = random_refinement(rng, ndim)
    learner = cls(cvq.Grid.from_points(old), cvq.Grid([-1], [1], [3]))
    learner.q = rng.normal(size=(len(learner.state_grid), 3))
    moved = refinement.transfer(learner, cvq.Grid.from_points(new))
    assert type(moved) is cls and moved.alpha == learner.alpha and moved.gamma == learner.gamma
    assert moved.action_grid == learner.action_grid
    ref = RefGrid(old)
    q_old = np.asarray(learner.q)
    old_vertices = {tuple(v): i for i, v in enumerate(np.asarray(learner.state_grid.vertices).reshape(-1, ndim))}
    for i, v in enumerate(np.asarray(moved.state_grid.vertices).reshape(-1, ndim)):
        literal = ref.dense_weights(v) @ q_old  # eq. (5), the dense double sum
        np.testing.assert_allclose(moved.q[i], literal, rtol=0, atol=1e-12)
        if tuple(v) in old_vertices:
            np.testing.assert_array_equal(moved.q[i], q_old[old_vertices[tuple(v)]])


@pytest.mark.parametrize("ndim", [1, 2, 3])
def test_cell_counts_match_a_literal_histogram(ndim):
    rng = np.random.default_rng(ndim)
    points, _ = random_refinement(rng, ndim)
    grid = cvq.Grid.from_points(points)
    lo, hi = np.array([p[0] for p in points]), np.array([p[-1] for p in points])
    x = rng.uniform(lo - 0.5, hi + 0.5, (500, ndim))
    x[:20] = np.array([rng.choice(p) for p in points])  # some points on breakpoints
    want = np.zeros([len(p) - 1 for p in points], dtype=np.int64)
    for row in x:
        cell = tuple(min(max(np.searchsorted(p, xk, side="right") - 1, 0), len(p) - 2) for p, xk in zip(points, row))
        want[cell] += 1
    np.testing.assert_array_equal(refinement.cell_counts(grid, x), want)


def switch_task(ndim, switch=0.6, k=4000, seed=0):
    """A one-step task whose best action is +1 below ``switch`` on the last axis and -1 above:
    reward u * sign(switch - x_last), every experience terminal."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(0, 1, (k, ndim))
    U = rng.uniform(-1, 1, (k, 1))
    R = U[:, 0] * np.sign(switch - X[:, -1])
    return X, U, R, X.copy(), np.ones(k, bool)


@pytest.mark.parametrize("ndim", [1, 2, 3])
def test_refinement_puts_breakpoints_near_the_switch(ndim):
    data = switch_task(ndim)
    learner = cvq.ContinuousQ(cvq.Grid([0.0] * ndim, [1.0] * ndim, [5] * ndim), cvq.Grid([-1], [1], [3]))
    refined, history = refinement.refine(learner, data, rounds=2, threshold=0.5, min_experiences=20)
    inserted = [ins for r in history["rounds"] for ins in r["insertions"]]
    assert inserted, history
    assert all(ins["axis"] == ndim - 1 for ins in inserted)
    assert all(abs(ins["position"] - 0.6) < 0.05 for ins in inserted), inserted
    points = refined.state_grid.points
    for k in range(ndim - 1):
        np.testing.assert_array_equal(points[k], np.linspace(0, 1, 5))
    # The paper's grid has no breakpoint within 0.1 of the switch; the refined one has.
    assert np.abs(points[-1] - 0.6).min() < 0.05


def test_history_records_grids_rounds_and_sweeps():
    data = switch_task(2)
    learner = cvq.ContinuousQ(cvq.Grid([0, 0], [1, 1], [5, 5]), cvq.Grid([-1], [1], [3]))
    before = np.asarray(learner.q).copy()
    refined, h = refinement.refine(learner, data, rounds=3, threshold=0.5, min_experiences=20)
    np.testing.assert_array_equal(learner.q, before)  # the learner passed in is not changed
    assert h["grids"][0] == learner.state_grid and h["grids"][-1] == refined.state_grid
    assert len(h["sweeps"]) == len(h["converged"]) == len(h["grids"])
    assert 1 <= len(h["rounds"]) <= 3 and all(s >= 1 for s in h["sweeps"])
    for r, g in zip(h["rounds"], h["grids"][1:]):
        assert r["vertices"] == len(g) and r["discontinuous_edges"] >= 1
    if len(h["rounds"]) < 3:
        assert h["stopped"].startswith("no discontinuity")
    # rounds=0: only the fit
    fitted, h0 = refinement.refine(learner, data, rounds=0)
    assert h0["rounds"] == [] and fitted.state_grid == learner.state_grid and len(h0["sweeps"]) == 1


@pytest.mark.parametrize("ndim", [1, 2, 3])
def test_a_table_without_discontinuity_leaves_the_grid_unchanged(ndim):
    grid = cvq.Grid([0.0] * ndim, [1.0] * ndim, [4] * ndim)
    learner = cvq.ContinuousQ(grid, cvq.Grid([-1], [1], [3]))
    q = np.zeros((len(grid), 3))
    q[:, 1] = 1.0 + np.arange(len(grid))  # the same best action everywhere, decided or not
    learner.q = q
    X = np.random.default_rng(0).uniform(0, 1, (1000, ndim))
    new, report = refinement.refine_grid(learner, X, threshold=0.0, min_experiences=1)
    assert new == grid and report["insertions"] == [] and report["discontinuous_edges"] == 0


@pytest.mark.parametrize("ndim", [1, 2, 3])
@pytest.mark.parametrize("min_experiences", [5, 20])
def test_no_supported_cell_is_made_thin(ndim, min_experiences):
    rng = np.random.default_rng(ndim * 7 + min_experiences)
    grid = cvq.Grid([0.0] * ndim, [1.0] * ndim, [5] * ndim)
    learner = cvq.ContinuousQ(grid, cvq.Grid([-1], [1], [3]))
    learner.q = rng.normal(size=(len(grid), 3))
    X = rng.uniform(0, 1, (10000, ndim)) ** 2  # crowded towards the low corner
    new, report = refinement.refine_grid(learner, X, threshold=0.3, min_experiences=min_experiences)
    assert report["insertions"]
    before, after = refinement.cell_counts(grid, X), refinement.cell_counts(new, X)
    old_points, new_points = grid.points, new.points
    for cell in itertools.product(*[range(len(p) - 1) for p in new_points]):
        parent = tuple(int(np.searchsorted(o, 0.5 * (p[i] + p[i + 1])) - 1)
                       for o, p, i in zip(old_points, new_points, cell))
        assert after[cell] >= min_experiences or before[parent] < min_experiences


BAD = [
    (dict(threshold=-0.1), "threshold"),
    (dict(threshold=float("nan")), "threshold"),
    (dict(min_experiences=0), "min_experiences"),
    (dict(min_experiences=-5), "min_experiences"),
    (dict(max_vertices=0), "max_vertices"),
]


@pytest.mark.parametrize("kw,arg", BAD)
def test_bad_settings_name_the_argument_and_keep_the_table(kw, arg):
    data = switch_task(2, k=500)
    learner = cvq.ContinuousQ(cvq.Grid([0, 0], [1, 1], [4, 4]), cvq.Grid([-1], [1], [3]))
    refinement.fit_until_stable(learner, data)
    before = np.asarray(learner.q).copy()
    with pytest.raises(ValueError, match=f"^{arg}:"):
        refinement.refine_grid(learner, data, **kw)
    with pytest.raises(ValueError, match=f"^{arg}:"):
        refinement.refine(learner, data, **kw)
    np.testing.assert_array_equal(learner.q, before)


@pytest.mark.parametrize("states,what", [
    (np.zeros((0, 2)), "empty"),
    (np.zeros((10, 3)), "shape"),
    (np.zeros(10), "shape"),
    (np.array([[0.1, np.nan]]), "finite"),
])
def test_bad_data_names_the_argument_and_keeps_the_table(states, what):
    learner = cvq.ContinuousQ(cvq.Grid([0, 0], [1, 1], [4, 4]), cvq.Grid([-1], [1], [3]))
    learner.q = np.random.default_rng(0).normal(size=(16, 3))
    before = np.asarray(learner.q).copy()
    with pytest.raises(ValueError, match="^data:"):
        refinement.refine_grid(learner, states)
    k = len(states)
    full = (states, np.zeros((k, 1)), np.zeros(k), states, np.ones(k, bool))
    with pytest.raises(ValueError, match="^data:"):
        refinement.refine(learner, full)
    with pytest.raises(ValueError, match="^data:"):
        refinement.cell_counts(learner.state_grid, states)
    np.testing.assert_array_equal(learner.q, before)


@pytest.mark.parametrize("rounds", [-1, 1.5, True, "2"])
def test_bad_rounds_are_rejected_before_anything_is_fitted(rounds):
    learner = cvq.ContinuousQ(cvq.Grid([0], [1], [4]), cvq.Grid([-1], [1], [3]))
    before = np.asarray(learner.q).copy()
    with pytest.raises(ValueError, match="^rounds:"):
        refinement.refine(learner, switch_task(1, k=200), rounds=rounds)
    np.testing.assert_array_equal(learner.q, before)


def test_transfer_to_a_grid_of_another_dimension_is_rejected():
    learner = cvq.ContinuousQ(cvq.Grid([0, 0], [1, 1], [3, 3]), cvq.Grid([-1], [1], [3]))
    with pytest.raises(ValueError, match="^state_grid:"):
        refinement.transfer(learner, cvq.Grid([0], [1], [3]))


def test_core_functions_reject_tables_of_the_wrong_shape():
    grid = cvq.Grid([0, 0], [1, 1], [3, 3])
    actions = np.array([[-1.0], [0.0], [1.0]])
    with pytest.raises(ValueError, match="^q:"):
        cvq._core.discontinuities(grid, np.zeros((8, 3)), actions)
    with pytest.raises(ValueError, match="^q:"):
        cvq._core.discontinuities(grid, np.zeros((9, 2)), actions)
    with pytest.raises(ValueError, match="^actions:"):
        cvq._core.discontinuities(grid, np.zeros((9, 3)), np.zeros(3))
    with pytest.raises(ValueError, match="^q:"):
        cvq._core.transfer_table(grid, np.zeros((9, 3, 1)), grid)
    with pytest.raises(TypeError, match="^q:"):
        cvq._core.discontinuities(grid, "table", actions)


# -- Agent.refine ---------------------------------------------------------------------------
def switch_agent(ndim, seed=0):
    import gymnasium as gym

    obs = gym.spaces.Box(0.0, 1.0, (ndim,), np.float64)
    act = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    return cvq.Agent(obs, act, state_num=5, action_num=3, seed=seed)


@pytest.mark.parametrize("ndim", [1, 2, 3])
def test_agent_refine_matches_the_plain_function_and_rebuilds_the_timing(ndim):
    data = switch_task(ndim)
    agent = switch_agent(ndim)
    bare = cvq.ContinuousQ(agent.state_grid, agent.action_grid, alpha=agent.alpha, gamma=agent.gamma)
    expected, plain = refinement.refine(bare, data, rounds=2, threshold=0.5, min_experiences=20)
    h = agent.refine(data, rounds=2, threshold=0.5, min_experiences=20)
    assert agent.state_grid == expected.state_grid != bare.state_grid
    np.testing.assert_array_equal(agent.q, expected.q)
    r = h["refine"]
    assert r["rounds"] == plain["rounds"] and r["sweeps"] == plain["sweeps"] and r["stopped"] == plain["stopped"]
    assert [cvq.Grid.from_points(g) for g in r["grids"]] == plain["grids"]
    assert h["sweeps"] == plain["sweeps"][-1] and h["converged"] == plain["converged"][-1]
    # The time to update follows the new grid: its dominant vertex indexes the refined grid.
    x = np.r_[np.full(ndim - 1, 0.5), 0.6]
    timing = agent._segmenter.timing
    timing.reset(x)
    i = timing.dominant_vertex
    assert i == int(agent.state_grid.nearest(x)) and abs(agent.state_grid.vertices[i][-1] - 0.6) < 0.05
    # the agent acts on the refined grid: below the switch +1, above it -1
    assert agent.act(np.r_[np.full(ndim - 1, 0.5), 0.3])[0] > 0.5
    assert agent.act(np.r_[np.full(ndim - 1, 0.5), 0.9])[0] < -0.5


@pytest.mark.parametrize("kw,arg", BAD + [(dict(rounds=-1), "rounds")])
def test_agent_refine_rejects_bad_settings_and_keeps_its_table(kw, arg):
    agent = switch_agent(2)
    data = switch_task(2, k=500)
    agent.fit(data)
    before, grid, history = np.asarray(agent.q).copy(), agent.state_grid, dict(agent.history)
    with pytest.raises(ValueError, match=f"^{arg}:"):
        agent.refine(data, **kw)
    np.testing.assert_array_equal(agent.q, before)
    assert agent.state_grid == grid and agent.history == history


@pytest.mark.parametrize("states", [np.zeros((0, 2)), np.zeros((10, 3))])
def test_agent_refine_rejects_bad_data_and_keeps_its_table(states):
    agent = switch_agent(2)
    agent.fit(switch_task(2, k=500))
    before = np.asarray(agent.q).copy()
    k = len(states)
    with pytest.raises(ValueError, match="^data:"):
        agent.refine((states, np.zeros((k, 1)), np.zeros(k), states, np.ones(k, bool)))
    np.testing.assert_array_equal(agent.q, before)


def test_agent_refine_takes_a_list_refines_a_tabular_agent_and_a_later_fit_keeps_the_record():
    data = switch_task(2)
    a, b = switch_agent(2), switch_agent(2)
    a.refine(data, threshold=0.5, min_experiences=20)
    b.refine(list(data), threshold=0.5, min_experiences=20)
    assert a.state_grid == b.state_grid and a.history == b.history
    record = a.history["refine"]
    a.fit(data)
    assert a.history["refine"] == record and a.state_grid == b.state_grid
    import gymnasium as gym

    t = cvq.Agent(gym.spaces.Box(0.0, 1.0, (2,)), gym.spaces.Box(-1.0, 1.0, (1,)), state_num=5,
                  action_num=3, method="tabular", seed=0)
    t.refine(data, threshold=0.5, min_experiences=20)
    assert isinstance(t.learner, cvq.TabularQ) and len(t.state_grid) > 25
