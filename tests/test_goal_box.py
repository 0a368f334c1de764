"""The goal's box in the state grid (cvq.refinement.refine_around, Agent.refine_around,
Args.goal_box): breakpoints where the goal tolerance says, contribution values that still sum
to one, experiences inside the goal disc that no longer reach the vertex above the goal, and
bad input."""
from __future__ import annotations

import numpy as np
import pytest

import cvq
from cvq import refinement

GOAL = (128.0, 110.0)
TOLERANCE = 10.0


def paper_grid():
    return cvq.Grid([0, 0], [256, 220], [9, 9])


def disc_points(k=400, seed=0):
    """Points inside the goal disc (within the tolerance of the goal, its edge excluded)."""
    rng = np.random.default_rng(seed)
    r = TOLERANCE * np.sqrt(rng.uniform(0, 0.999, k))
    t = rng.uniform(0, 2 * np.pi, k)
    return np.c_[GOAL[0] + r * np.cos(t), GOAL[1] + r * np.sin(t)]


def weight_on(grid, x, vertex):
    """The contribution value (eq. 2-3) of ``vertex`` for every row of ``x``."""
    i = int(grid.nearest(np.asarray(vertex, dtype=np.float64)))
    assert np.allclose(grid.vertices[i], vertex)
    return np.array([dict(zip(*map(np.ravel, grid.weights(p)))).get(i, 0.0) for p in x])


def test_breakpoints_where_the_goal_tolerance_says():
    grid = refinement.refine_around(paper_grid(), GOAL, TOLERANCE)
    x, y = grid.points
    np.testing.assert_allclose(x, [0, 32, 64, 96, 118, 128, 138, 160, 192, 224, 256])
    np.testing.assert_allclose(y, [0, 27.5, 55, 82.5, 100, 110, 120, 137.5, 165, 192.5, 220])
    assert grid.shape == (11, 11) and not grid.is_uniform and grid.interpolation == "multilinear"
    # one half width per axis
    x, y = refinement.refine_around(paper_grid(), GOAL, [TOLERANCE, 5.0]).points
    assert {118, 138} <= set(x) and {105, 115} <= set(y) and 100 not in set(y)


def test_a_breakpoint_the_grid_has_is_kept_once_and_the_interpolation_stays():
    grid = refinement.refine_around(paper_grid(), GOAL, [32.0, 27.5])
    assert grid == paper_grid()
    simplex = cvq.Grid([0, 0], [256, 220], [9, 9], interpolation="simplex")
    assert refinement.refine_around(simplex, GOAL, TOLERANCE).interpolation == "simplex"


def test_contribution_values_still_sum_to_one_and_reproduce_the_state():
    grid = refinement.refine_around(paper_grid(), GOAL, TOLERANCE)
    rng = np.random.default_rng(1)
    for x in np.r_[rng.uniform([0, 0], [256, 220], (300, 2)), disc_points(100)]:
        idx, w = grid.weights(x)
        assert (w >= 0).all() and abs(w.sum() - 1) < 1e-12          # eq. (4)
        np.testing.assert_allclose(w @ grid.vertices[idx], x, atol=1e-9)


def test_the_goal_disc_no_longer_reaches_the_vertex_above():
    x = disc_points()
    above = (128.0, 82.5)
    assert weight_on(paper_grid(), x, above).max() > 0.3   # the paper's grid: up to 10 / 27.5
    grid = refinement.refine_around(paper_grid(), GOAL, TOLERANCE)
    assert weight_on(grid, x, above).max() == 0.0
    # every vertex a disc point reaches lies in the goal's box
    reached = np.unique(np.concatenate([grid.weights(p)[0][grid.weights(p)[1] > 0] for p in x]))
    box = grid.vertices[reached]
    assert (np.abs(box - GOAL) <= TOLERANCE + 1e-9).all() and len(reached) == 9


def test_an_update_inside_the_disc_leaves_the_row_above_untouched():
    actions = cvq.Grid([-1, -1], [1, 1], [5, 5])
    x, u = np.array([127.0, 104.0]), np.zeros(2)   # in the disc, above the goal
    for grid, touched in ((paper_grid(), True), (refinement.refine_around(paper_grid(), GOAL, TOLERANCE), False)):
        learner = cvq.ContinuousQ(grid, actions, alpha=0.2, gamma=0.9)
        learner.update(x, u, 30.0, x, False)                          # eq. (9)
        row = np.asarray(learner.q)[int(grid.nearest([128.0, 82.5]))]
        assert (row != 0).any() == touched


def small_data(k=600, seed=2):
    rng = np.random.default_rng(seed)
    X = rng.uniform([0, 0], [256, 220], (k, 2))
    U = rng.uniform(-1, 1, (k, 2))
    R = (np.hypot(*(X - GOAL).T) < TOLERANCE).astype(float)
    return X, U, R, np.clip(X + rng.normal(0, 5, (k, 2)), 0, [256, 220]), np.zeros(k, dtype=bool)


def image_agent():
    import gymnasium as gym

    obs = gym.spaces.Box(np.zeros(2, np.float32), np.array([256, 220], np.float32))
    return cvq.Agent(obs, gym.spaces.Box(-1.0, 1.0, (2,), np.float32), state_num=9, action_num=5, seed=0)


def test_agent_refine_around_carries_the_table_over_by_eq5_and_rebuilds_the_timing():
    agent = image_agent()
    data = small_data()
    agent.fit(data, max_sweeps=5)
    old_grid, old_q = agent.state_grid, np.asarray(agent.q).copy()
    grid = agent.refine_around(GOAL, TOLERANCE)
    assert agent.state_grid == grid == refinement.refine_around(old_grid, GOAL, TOLERANCE)
    np.testing.assert_allclose(agent.q, cvq._core.transfer_table(old_grid, old_q, grid))
    for i, v in enumerate(old_grid.vertices):  # the shared vertices keep their rows
        np.testing.assert_array_equal(np.asarray(agent.q)[int(grid.nearest(v))], old_q[i])
    timing = agent._segmenter.timing
    timing.reset(np.array([119.0, 101.0]))
    assert np.allclose(grid.vertices[timing.dominant_vertex], [118, 100])
    agent.fit(data, max_sweeps=2)  # learning goes on on the new grid
    assert np.asarray(agent.q).shape == (121, 25)


@pytest.mark.parametrize("center, half_width, arg", [
    ((128.0,), 10.0, "center"),
    ((128.0, float("nan")), 10.0, "center"),
    (GOAL, 0.0, "half_width"),
    (GOAL, -10.0, "half_width"),
    (GOAL, float("inf"), "half_width"),
    (GOAL, (10.0, 10.0, 10.0), "half_width"),
    (GOAL, (10.0, 0.0), "half_width"),
    (GOAL, 120.0, "half_width"),   # 110 + 120 lies past the image's 220
    ((5.0, 110.0), 10.0, "half_width"),
])
def test_bad_input_names_the_argument_and_keeps_the_agent(center, half_width, arg):
    with pytest.raises(ValueError, match=f"^{arg}:"):
        refinement.refine_around(paper_grid(), center, half_width)
    agent = image_agent()
    agent.fit(small_data(), max_sweeps=2)
    before, grid = np.asarray(agent.q).copy(), agent.state_grid
    with pytest.raises(cvq.ArgumentError, match=f"^{arg}:"):
        agent.refine_around(center, half_width)
    np.testing.assert_array_equal(agent.q, before)
    assert agent.state_grid == grid


def test_non_numeric_input_is_a_type_error():
    with pytest.raises(TypeError, match="^half_width:"):
        refinement.refine_around(paper_grid(), GOAL, "ten")
    with pytest.raises(TypeError, match="^center:"):
        refinement.refine_around(paper_grid(), ["a", "b"], TOLERANCE)


def test_the_pipeline_gives_the_box_to_cvq_annealed_only():
    from cvq.paper.experiment import Args, make_agent, make_env

    env = make_env("analytic")
    try:
        boxed = Args(goal_box=1.0)
        x, y = make_agent(env, "cvq_annealed", boxed).state_grid.points
        assert {118, 138} <= set(x) and {100, 120} <= set(y)
        for method in ("cvq", "tabular"):
            assert make_agent(env, method, boxed).state_grid == paper_grid()
        assert make_agent(env, "cvq_annealed", Args(goal_box=None)).state_grid == paper_grid()
    finally:
        env.close()
    env = make_env("analytic", goal_tolerance=5.0)  # the box follows the env's tolerance
    try:
        x, _ = make_agent(env, "cvq_annealed", Args(goal_box=2.0, goal_tolerance=5.0)).state_grid.points
        assert {118, 138} <= set(x) and 123 not in set(x)
        x, _ = make_agent(env, "cvq_annealed", Args(goal_box=1.0, goal_tolerance=5.0)).state_grid.points
        assert {123, 133} <= set(x)
    finally:
        env.close()


# -- the goal disc's experiences replayed from the goal (cvq.goal, Args.goal_attribution) ------
def test_attribution_moves_the_disc_starts_to_the_goal_and_keeps_the_rest():
    from cvq import goal

    X, U, R, XN, T = data = small_data(k=2000)
    X2, U2, R2, XN2, T2 = goal.attribute_to_goal(data, GOAL, TOLERANCE)
    disc = np.hypot(*(X - GOAL).T) <= TOLERANCE
    assert 5 < disc.sum() < len(X)
    np.testing.assert_array_equal(X2[disc], np.tile(GOAL, (disc.sum(), 1)))
    np.testing.assert_array_equal(X2[~disc], X[~disc])
    for new, old in ((U2, U), (R2, R), (XN2, XN), (T2, T)):
        np.testing.assert_array_equal(new, old)
    assert not np.shares_memory(X2, X) and (X[disc] != GOAL).any()   # the data set is not changed


def test_attributed_experiences_reach_the_goal_vertex_only():
    from cvq import goal

    actions = cvq.Grid([-1, -1], [1, 1], [5, 5])
    X = disc_points(50)
    data = (X, np.zeros((50, 2)), np.full(50, 30.0), X, np.zeros(50, dtype=bool))
    for attributed, rows in ((False, 4), (True, 1)):
        learner = cvq.ContinuousQ(paper_grid(), actions, alpha=0.2, gamma=0.9)
        learner.fit(*(goal.attribute_to_goal(data, GOAL, TOLERANCE) if attributed else data), epochs=1)
        touched = np.flatnonzero((np.asarray(learner.q) != 0).any(axis=1))
        assert len(touched) >= rows and (len(touched) == 1) == attributed
        assert int(paper_grid().nearest(GOAL)) in touched


@pytest.mark.parametrize("center, radius, arg", [
    ((128.0,), 10.0, "center"), ((float("nan"), 110.0), 10.0, "center"),
    (GOAL, 0.0, "radius"), (GOAL, -1.0, "radius"), (GOAL, float("nan"), "radius"), (GOAL, (1.0, 2.0), "radius"),
])
def test_attribution_bad_input_names_the_argument(center, radius, arg):
    from cvq import goal

    with pytest.raises(cvq.ArgumentError, match=f"^{arg}:"):
        goal.attribute_to_goal(small_data(), center, radius)
    with pytest.raises(TypeError, match="^radius:"):
        goal.attribute_to_goal(small_data(), GOAL, "ten")


def test_the_pipeline_attributes_for_cvq_annealed_only():
    from cvq.paper.experiment import Args, train

    data = small_data(k=1500)
    plain, attributed = image_agent(), image_agent()
    args = Args(goal_attribution=1.0, max_sweeps=3, anneal_halvings=None, progress=False)
    train(plain, data, args, enhanced=False, goal_tolerance=TOLERANCE)
    train(attributed, data, args, enhanced=True, goal_tolerance=TOLERANCE)
    reference = image_agent()
    from cvq import goal
    reference.fit(goal.attribute_to_goal(data, GOAL, TOLERANCE), max_sweeps=3)
    np.testing.assert_array_equal(attributed.q, reference.q)
    assert not np.array_equal(plain.q, attributed.q)
    with pytest.raises(ValueError, match="goal_tolerance"):
        train(image_agent(), data, args, enhanced=True)
