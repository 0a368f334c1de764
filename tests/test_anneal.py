"""cvq.replay.anneal and Agent.anneal (replay on with a halving step size) against the literal
schedule, sweep by sweep, and what the schedule is for: entries that average their targets."""
from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest

import cvq
from cvq.replay import anneal, fit_until_stable

from test_core_replay import LEARNERS, data, grids


def literal(learner, X, U, R, Xn, T, *, halvings, every, tail, shuffle=None):
    """Sweep k at alpha / 2**min(k // every, halvings), one learner.fit(epochs=1) each."""
    alpha0, td = learner.alpha, []
    for k in range(every * halvings + tail):
        learner.alpha = alpha0 / 2.0 ** min(k // every, halvings)
        err = learner.fit(X, U, R, Xn, T, epochs=1, shuffle=None if shuffle is None else shuffle + k)
        td.append(float(err[-1]))
    learner.alpha = alpha0
    return td


@pytest.mark.parametrize("kind", sorted(LEARNERS))
@pytest.mark.parametrize("shuffle", [None, 5])
@pytest.mark.parametrize("schedule", [dict(halvings=3, every=4, tail=6), dict(halvings=0, every=1, tail=3)])
def test_anneal_is_the_literal_schedule(kind, shuffle, schedule):
    g, ga = grids()
    D = data()
    a, b = LEARNERS[kind](g, ga, alpha=0.3, gamma=0.8), LEARNERS[kind](g, ga, alpha=0.3, gamma=0.8)
    fit_until_stable(a, D, max_sweeps=5, until_stable=False)
    fit_until_stable(b, D, max_sweeps=5, until_stable=False)
    want = literal(a, *D, shuffle=shuffle, **schedule)
    h = anneal(b, D, shuffle=shuffle, **schedule)
    np.testing.assert_array_equal(a.q, b.q)
    assert h["td"] == want
    n = schedule["every"] * schedule["halvings"] + schedule["tail"]
    assert h["sweeps"] == n == len(h["alpha"]) == len(h["changed"])
    assert h["alpha"][0] == 0.3 and h["alpha"][-1] == 0.3 / 2 ** schedule["halvings"]
    assert b.alpha == 0.3  # restored


def test_annealed_entries_average_their_targets():
    """One state, one action, terminal noisy rewards: at a constant alpha the entry follows the
    last few rewards of the recorded order; annealed, it comes near their mean."""
    g, ga = cvq.Grid([0.0], [1.0], [2]), cvq.Grid([0.0], [1.0], [2])
    rng = np.random.default_rng(0)
    n = 500
    R = np.r_[rng.normal(1.0, 1.0, n - 20), rng.normal(3.0, 0.1, 20)]  # the last rewards run high
    X, U = np.zeros((n, 1)), np.zeros((n, 1))
    D = (X, U, R, X, np.ones(n, bool))
    const, annealed = (cvq.ContinuousQ(g, ga, alpha=0.2, gamma=0.9) for _ in range(2))
    fit_until_stable(const, D, max_sweeps=60, until_stable=False)
    fit_until_stable(annealed, D, max_sweeps=10, until_stable=False)
    anneal(annealed, D, halvings=8, every=5, tail=10)
    mean = R.mean()
    assert abs(const.q[0, 0] - mean) > 1.5  # the last ~10 rewards, about 3
    assert abs(annealed.q[0, 0] - mean) < 0.3


@pytest.mark.parametrize("bad", [dict(halvings=-1), dict(every=0), dict(tail=0), dict(halvings=1.5),
                                 dict(every=True)])
def test_bad_schedules_are_refused_and_nothing_changes(bad):
    g, ga = grids()
    D = data()
    l = cvq.ContinuousQ(g, ga, alpha=0.3, gamma=0.8)
    fit_until_stable(l, D, max_sweeps=3, until_stable=False)
    before = l.q.copy()
    name = next(iter(bad))
    with pytest.raises(ValueError, match=f"anneal: {name}"):
        anneal(l, D, **bad)
    np.testing.assert_array_equal(l.q, before)
    assert l.alpha == 0.3


def test_bad_data_leaves_alpha_and_table_alone():
    g, ga = grids()
    l = cvq.ContinuousQ(g, ga, alpha=0.3, gamma=0.8)
    before = l.q.copy()
    with pytest.raises(ValueError, match="empty"):
        anneal(l, tuple(np.zeros((0, 2)) for _ in range(4)) + (np.zeros(0, bool),))
    assert l.alpha == 0.3
    np.testing.assert_array_equal(l.q, before)


def test_agent_anneal_records_its_schedule():
    obs = gym.spaces.Box(0.0, 1.0, (2,), np.float64)
    act = gym.spaces.Box(-1.0, 1.0, (2,), np.float64)
    agent = cvq.Agent(obs, act, state_num=6, action_num=3, seed=0, alpha=0.3, gamma=0.8)
    D = data()
    agent.fit(D, max_sweeps=20)
    twin = copy.deepcopy(agent)
    h = agent.anneal(D, halvings=2, every=3, tail=4)
    assert agent.history["anneal"] is h and h["sweeps"] == 10
    literal(twin.learner, *D, halvings=2, every=3, tail=4)
    np.testing.assert_array_equal(agent.learner.q, twin.learner.q)
