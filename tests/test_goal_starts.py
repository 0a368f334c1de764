"""Collection episodes that start at the goal: cvq.envs.goal_starts."""
import numpy as np
import pytest

from cvq.envs import GOAL
from cvq.paper.evaluation import make_env
from cvq.envs.goal_starts import GoalStarts


def _starts(share, seed, n=60):
    env = GoalStarts(make_env("analytic", None, terminate_on_goal=False), share, seed=seed)
    try:
        obs = [env.reset(seed=seed)[0]] + [env.reset()[0] for _ in range(n - 1)]
        return np.hypot(*(np.asarray(obs) - np.asarray(GOAL)).T)
    finally:
        env.close()


def test_a_share_of_the_episodes_starts_near_the_goal():
    err = _starts(0.5, seed=3)
    near = err < 20  # the env's own start keeps the ball more than 2 tolerances (20 px) away
    assert 0.3 < near.mean() < 0.7, near.mean()
    assert (err < 10).any()  # some inside the goal disc
    np.testing.assert_array_equal(err, _starts(0.5, seed=3))
    assert (_starts(0.0, seed=3, n=20) > 20).all()


def test_holding_still_at_a_goal_start_stays_at_the_goal():
    env = GoalStarts(make_env("analytic", None, terminate_on_goal=False), 1.0, seed=0)
    obs, _ = env.reset(seed=0)
    total = 0.0
    for _ in range(30):
        nxt, r, *_ = env.step(np.zeros(2, np.float32))
        total += r
    env.close()
    assert np.hypot(*(nxt - obs)) < 0.5
    assert total == 30.0 or np.hypot(*(obs - np.asarray(GOAL))) > 10


def test_bad_share():
    with pytest.raises(ValueError, match="share"):
        GoalStarts(make_env("analytic", None), 1.5, seed=0)


def test_collect_goal_starts_validated(tmp_path):
    from cvq.paper.experiment import Args, run

    with pytest.raises(ValueError, match="collect_goal_starts"):
        run(Args(out=str(tmp_path), collect_goal_starts=-0.1, progress=False), quiet=True)
