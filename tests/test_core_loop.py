"""Agent.learn's loop in the core (cvq.OnlineRun, cvq.core_loop) against the Python loop it
replaces (``learn(..., fast=False)``, the literal per-frame loop): the same seed gives the same
table, memory, actions and generator, bit for bit; and its bad input."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import cvq
from cvq import core_loop, recipes
from cvq.rollout import env_loop
from conftest import CARTPOLE_BOUNDS


class Recorder(gym.Wrapper):
    """Keeps every action the env is stepped with."""

    def __init__(self, env):
        super().__init__(env)
        self.actions = []

    def step(self, action):
        self.actions.append(np.array(action, dtype=np.float64).reshape(-1))
        return self.env.step(action)


def _cartpole_recipe(env, seed):
    return recipes.agent(env, "balance", seed=seed, memory_size=2000, **CARTPOLE_BOUNDS)


def _cartpole_plain(env, seed):
    return cvq.Agent(env, seed=seed, timing=False, **CARTPOLE_BOUNDS)


def _pendulum(env, seed):
    return cvq.Agent(env, state_num=5, action_num=5, gamma=0.95, seed=seed, timeout=4, memory_size=500,
                     replays=3)


def _mountain_car_tabular(env, seed):
    return cvq.Agent(env, state_num=7, method="tabular", seed=seed, timeout=5, memory_size=300, replays=2,
                     initial_q=0.0)


CASES = {
    "CartPole-v1 balance recipe": ("CartPole-v1", _cartpole_recipe, dict(recipes.RECIPES["balance"].schedule())),
    "CartPole-v1 every frame": ("CartPole-v1", _cartpole_plain, {}),
    "Pendulum-v1 Box actions": ("Pendulum-v1", _pendulum, dict(exploration_initial_eps=0.9,
                                                               exploration_final_eps=0.1,
                                                               exploration_fraction=0.6)),
    "MountainCar-v0 tabular": ("MountainCar-v0", _mountain_car_tabular, dict(exploration_final_eps=0.0,
                                                                             exploration_fraction=0.3)),
}


def _run(env_id, make, schedule, seed, fast, frames=(3000,), progress_bar=False):
    env = Recorder(gym.make(env_id))
    agent = make(env, seed)
    for k, n in enumerate(frames):
        agent.learn(env, n, reset_num_timesteps=k == 0, fast=fast, progress_bar=progress_bar, **schedule)
    env.close()
    return agent, env.actions


def _assert_same(a, b, actions_a, actions_b):
    assert len(actions_a) == len(actions_b)
    assert all(np.array_equal(x, y) for x, y in zip(actions_a, actions_b))
    assert np.array_equal(a.q, b.q)  # bit for bit, not approximately
    assert a.np_random.bit_generator.state == b.np_random.bit_generator.state
    assert (a.num_timesteps, a.exploration_rate) == (b.num_timesteps, b.exploration_rate)
    if a.memory is not None:
        assert a.memory.__getstate__()["rng"] == b.memory.__getstate__()["rng"]
        for x, y in zip(a.memory.arrays(), b.memory.arrays()):
            assert np.array_equal(x, y)


@pytest.mark.parametrize("case", list(CASES))
def test_the_core_loop_learns_what_the_python_loop_learns(case):
    env_id, make, schedule = CASES[case]
    probe = gym.make(env_id)
    assert core_loop.serves(make(probe, 3), env_loop(probe), callback_active=False), "the core's loop runs"
    fast, fast_actions = _run(env_id, make, schedule, seed=3, fast=True)
    slow, slow_actions = _run(env_id, make, schedule, seed=3, fast=False)
    _assert_same(fast, slow, fast_actions, slow_actions)
    assert np.any(fast.q != make(gym.make(env_id), 3).q), "it learned something"


def test_a_continued_run_and_the_progress_bar_keep_the_identity():
    env_id, make, schedule = CASES["CartPole-v1 balance recipe"]
    fast, fast_actions = _run(env_id, make, schedule, seed=5, fast=True, frames=(700, 1300), progress_bar=True)
    slow, slow_actions = _run(env_id, make, schedule, seed=5, fast=False, frames=(700, 1300))
    _assert_same(fast, slow, fast_actions, slow_actions)
    assert fast.num_timesteps == 2000


def test_a_callback_takes_the_python_loop_and_sees_every_frame():
    env = gym.make("CartPole-v1")
    agent = _cartpole_plain(env, 0)
    assert not core_loop.serves(agent, env_loop(env), callback_active=True)
    seen = []
    agent.learn(env, 50, callback=lambda locals_, _: seen.append(locals_["num_timesteps"]))
    assert seen == list(range(1, 51))


# -- cvq.OnlineRun's arguments -------------------------------------------------------------------
def _learner():
    return cvq.ContinuousQ(cvq.Grid([0.0, 0.0], [1.0, 1.0], [3, 3]), cvq.Grid([-1.0], [1.0], [3]))


def _generator(seed=0):
    return np.random.default_rng(seed).bit_generator.state


def test_online_run_draws_numpys_stream_and_hands_it_back():
    learner = _learner()
    g = np.random.default_rng(4)
    run = cvq.OnlineRun(learner, 5, g.bit_generator.state, exploration_initial_eps=1.0,
                        exploration_final_eps=1.0, action_dtype="float64")
    actions = [run.start([0.5, 0.5])]
    for k in range(4):
        actions.append(run.step([0.1 * k, 0.5], 1.0, False, False))
    assert run.step([0.2, 0.2], 1.0, False, False) is None and run.num_timesteps == 5
    assert run.updates == 5
    want = g.uniform(-1.0, 1.0, (5, 1))
    np.testing.assert_array_equal(np.array(actions), want)
    assert run.generator == g.bit_generator.state


@pytest.mark.parametrize("kw, err, arg", [
    (dict(learner=None), TypeError, "learner"),
    (dict(generator={"bit_generator": "MT19937"}), ValueError, "generator"),
    (dict(generator=[1, 2]), TypeError, "generator"),
    (dict(total_timesteps=0), ValueError, "total_timesteps"),
    (dict(total_timesteps=2.5), TypeError, "total_timesteps"),
    (dict(num_timesteps=10), ValueError, "num_timesteps"),
    (dict(exploration_initial_eps=1.5), ValueError, "exploration_initial_eps"),
    (dict(exploration_fraction=0.0), ValueError, "exploration_fraction"),
    (dict(exploration_final_eps="a"), TypeError, "exploration_final_eps"),
    (dict(replays=2), ValueError, "replays"),
    (dict(action_dtype="int8"), ValueError, "action_dtype"),
    (dict(memory=cvq.Memory(cvq.ContinuousQ(cvq.Grid([0.0], [1.0], [3]), cvq.Grid([0.0], [1.0], [2])), 5)),
     ValueError, "learner"),
    (dict(timing=cvq.UpdateTiming(cvq.Grid([0.0, 0.0], [2.0, 1.0], [3, 3]))), ValueError, "timing"),
    (dict(timing="yes"), TypeError, "timing"),
])
def test_online_run_bad_arguments(kw, err, arg):
    args = dict(learner=_learner(), total_timesteps=10, generator=_generator())
    args.update(kw)
    with pytest.raises(err, match=arg):
        cvq.OnlineRun(args.pop("learner"), args.pop("total_timesteps"), args.pop("generator"), **args)


@pytest.mark.parametrize("call, err, arg", [
    (lambda run: run.step([0.5, 0.5], 1.0, False, False), ValueError, "step"),
    (lambda run: run.start([0.5]), ValueError, "observation"),
    (lambda run: run.start([[0.5, 0.5]]), ValueError, "observation"),
    (lambda run: run.start("ab"), TypeError, "observation"),
    (lambda run: (run.start([0.5, 0.5]), run.step([np.nan, 0.5], 1.0, False, False)), ValueError, "observation"),
    (lambda run: (run.start([0.5, 0.5]), run.step([0.5, 0.5], None, False, False)), TypeError, "reward"),
    (lambda run: (run.start([0.5, 0.5]), run.step([0.5, 0.5], np.inf, False, False)), ValueError, "reward"),
])
def test_online_run_bad_frames(call, err, arg):
    learner = _learner()
    run = cvq.OnlineRun(learner, 10, _generator(), timing=cvq.UpdateTiming(learner.state_grid))
    q = learner.q.copy()
    with pytest.raises(err, match=arg):
        call(run)
    assert np.array_equal(learner.q, q) and run.num_timesteps == 0
