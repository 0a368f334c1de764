"""cvq.recipes' families: optimism from the goal, the swing-up family, and overrides of a
recipe's fields (the rest of the recipes' tests: tests/test_online.py)."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import cvq
from cvq import recipes
from cvq.online import optimistic_q


def test_goal_optimism_is_the_goals_reward():
    env = gym.make("MountainCarContinuous-v0")  # +100 at the goal, which ends the episode
    agent = recipes.agent(env, "goal", seed=100, reward_max=100.0)
    assert np.all(agent.q == 100.0)
    summed = recipes.agent(env, "goal", seed=100, reward_max=100.0, optimism="sum")
    assert np.all(summed.q == optimistic_q(100.0, recipes.RECIPES["goal"].gamma, summed.timeout))
    assert summed.q.max() > 100 * agent.q.max()  # the discounted sum of 100 per frame
    none = recipes.agent(env, "goal", seed=100, optimism="none")  # no bound needed
    assert np.all(none.q == 0.0)
    with pytest.raises(cvq.ArgumentError, match="^optimism"):
        recipes.agent(env, "goal", seed=100, reward_max=100.0, optimism="high")


def test_swingup_family_explores_at_random_throughout():
    r = recipes.RECIPES["swingup"]
    assert r.schedule()["exploration_initial_eps"] == r.schedule()["exploration_final_eps"] == 1.0
    env = gym.make("Pendulum-v1")
    agent = recipes.agent(env, "swingup", seed=100)
    assert (agent.gamma, agent.replays) == (r.gamma, r.replays) and np.all(agent.q == 0.0)
    probe = cvq.Grid(env.observation_space.low, env.observation_space.high, [r.state_num] * 3)
    assert agent.timeout == recipes.interval_for(env, probe, seed=100, extra=r.interval_extra)["timeout"]


def test_recipe_field_overrides_shape_what_is_derived():
    env = gym.make("MountainCar-v0")
    coarse = recipes.agent(env, "goal", seed=100, reward_max=-1.0)
    fine = recipes.agent(env, "goal", seed=100, reward_max=-1.0, state_num=15, interval_extra=0,
                         exploration_initial_eps=0.5)  # a schedule field: the recipe's, not Agent's
    assert fine.state_num == [15, 15] and coarse.state_num == [9, 9]
    grid = cvq.Grid(env.observation_space.low, env.observation_space.high, [15, 15])
    stay = int(round(recipes.dwell_frames(env, grid, seed=100)))  # measured on 15 points
    assert fine.timeout == max(stay, recipes.RECIPES["goal"].interval_min)
    assert fine.timeout < coarse.timeout  # smaller cells, shorter stays
    kept = {"state_num": 15, "alpha": 0.5, "hysteresis": 0.02}
    r = recipes.recipe_with(recipes.RECIPES["goal"], kept)
    assert (r.state_num, r.alpha, kept) == (15, 0.5, {"hysteresis": 0.02})
    with pytest.raises(cvq.ArgumentError, match="^extra"):
        recipes.interval_for(env, grid, 100, 0, extra=-1)


def test_goal_interval_is_the_median_stay_at_least_three_frames():
    r = recipes.RECIPES["goal"]
    car = gym.make("MountainCar-v0")  # long stays: the median itself
    grid = cvq.Grid(car.observation_space.low, car.observation_space.high, [r.state_num] * 2)
    stay = int(round(recipes.dwell_frames(car, grid, seed=101)))
    assert stay > r.interval_min
    assert recipes.agent(car, "goal", seed=101, reward_max=-1.0).timeout == stay
    acro = recipes.observation_env(gym.make("Acrobot-v1"))  # a cell every frame: the minimum
    assert recipes.agent(acro, "goal", seed=101, reward_max=0.0).timeout == r.interval_min == 3
    assert recipes.interval_for(acro, cvq.Grid(acro.observation_space.low, acro.observation_space.high,
                                               [r.state_num] * 4), 500, 101, extra=0, minimum=1)["timeout"] == 1
    with pytest.raises(cvq.ArgumentError, match="^minimum"):
        recipes.interval_for(car, grid, 100, 0, minimum=0)
