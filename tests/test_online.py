"""Online learning's memory (cvq.Memory, Agent(memory_size, replays)), optimism
(cvq.online.optimistic_q, Agent(initial_q)), the interval rule and the recipes (cvq.recipes),
and the angle wrapper (cvq.wrappers.AnglesFromCosSin)."""
from __future__ import annotations

import copy
import math

import gymnasium as gym
import numpy as np
import pytest

import cvq
from cvq import recipes
from cvq.online import optimistic_q
from cvq.wrappers import AnglesFromCosSin
from reference import RefContinuousQ, RefGrid, RefTabularQ


def _learners(kind):
    s, a = ([0.0, -1.0], [1.0, 1.0], [4, 3]), ([-1.0], [1.0], [3])
    core = (cvq.ContinuousQ if kind == "cvq" else cvq.TabularQ)(
        cvq.Grid(*s), cvq.Grid(*a), alpha=0.3, gamma=0.8)
    ref = (RefContinuousQ if kind == "cvq" else RefTabularQ)(RefGrid.uniform(*s), RefGrid.uniform(*a),
                                                            alpha=0.3, gamma=0.8)
    return core, ref


def _experiences(k, seed=0):
    g = np.random.default_rng(seed)
    x, xn = g.uniform([0, -1], [1, 1], (k, 2)), g.uniform([0, -1], [1, 1], (k, 2))
    return [(x[i], g.uniform(-1, 1, 1), float(g.normal()), xn[i], bool(i % 4 == 3)) for i in range(k)]


@pytest.mark.parametrize("kind", ["cvq", "tabular"])
def test_memory_replay_is_the_literal_update_on_the_drawn_experiences(kind):
    core, ref = _learners(kind)
    memory = cvq.Memory(core, capacity=4, seed=3)
    stored = []
    for e in _experiences(6):
        td = memory.learn(core, *e, replays=0)
        assert td == pytest.approx(ref.update(*e), abs=1e-12)  # eq. (9) / (1)
        stored = (stored + [e])[-4:]
    assert len(memory) == 4 and memory.capacity == 4
    X, U, R, XN, T = memory.arrays()
    # the ring keeps the 4 newest; once full, the oldest sits at the write position
    assert sorted(R.tolist()) == sorted(e[2] for e in stored)
    drawn = memory.replay(core, 25)
    assert drawn.shape == (25,) and set(drawn.tolist()) <= set(range(4)) and len(set(drawn.tolist())) > 1
    for k in drawn:
        ref.update(X[k], U[k], R[k], XN[k], bool(T[k]))
    np.testing.assert_allclose(core.q, ref.q, atol=1e-12)


def test_memory_learn_replays_after_storing_and_resumes_draw_for_draw():
    core, _ = _learners("cvq")
    memory = cvq.Memory(core, capacity=10, seed=5)
    for e in _experiences(8):
        memory.learn(core, *e, replays=3)
    twin_core, twin = copy.deepcopy(core), cvq.Memory.from_state(memory.__getstate__())
    assert twin.arrays()[2].tolist() == memory.arrays()[2].tolist()
    np.testing.assert_array_equal(memory.replay(core, 7), twin.replay(twin_core, 7))
    np.testing.assert_array_equal(core.q, twin_core.q)
    # replays learn something: the same experiences without them give another table
    plain, _ = _learners("cvq")
    for e in _experiences(8):
        plain.update(*e)
    assert not np.allclose(plain.q, core.q)


def test_memory_rejects_bad_input_and_learns_nothing():
    core, _ = _learners("cvq")
    memory = cvq.Memory(core, capacity=3)
    x, u, r, xn, t = _experiences(1)[0]
    q = core.q.copy()
    for args, arg in [((x[:1], u, r, xn, t), "x"), ((x, [5.0, 1.0], r, xn, t), "u"),
                      ((x, u, math.nan, xn, t), "r"), ((x, u, r, [np.inf, 0.0], t), "x_next")]:
        with pytest.raises(cvq.ArgumentError, match=f"^{arg}"):
            memory.learn(core, *args)
    with pytest.raises(cvq.ArgumentError, match="^replays"):
        memory.learn(core, x, u, r, xn, t, replays=-1)
    with pytest.raises(TypeError):
        memory.learn(core, x, u, r, xn, t, replays=1.5)
    other = cvq.ContinuousQ(cvq.Grid([0.0], [1.0], [3]), cvq.Grid([-1.0], [1.0], [3]))
    with pytest.raises(ValueError, match="^learner"):
        memory.learn(other, [0.5], [0.0], 1.0, [0.5])
    assert len(memory) == 0 and np.array_equal(core.q, q)
    with pytest.raises(cvq.ArgumentError, match="^capacity"):
        cvq.Memory(core, 0)
    with pytest.raises(TypeError, match="capacity"):
        cvq.Memory(core, 2.0)
    with pytest.raises(ValueError, match="^x"):
        cvq.Memory.from_state({**memory.__getstate__(), "x": np.zeros(3)})


# -- the agent ---------------------------------------------------------------------------------
def _pendulum_agent(**kw):
    env = gym.make("Pendulum-v1")
    return env, cvq.Agent(env, state_num=5, action_num=3, timing=False, seed=2, **kw)


def test_agent_memory_replays_in_learn():
    env, agent = _pendulum_agent(memory_size=500, replays=4)
    agent.learn(env, 600)
    assert len(agent.memory) == 500 and agent.replays == 4
    env, plain = _pendulum_agent()
    plain.learn(env, 600)
    assert plain.memory is None and not np.allclose(plain.q, agent.q)


def test_save_load_with_memory_continues_exactly(tmp_path):
    env_a, a = _pendulum_agent(memory_size=300, replays=3)
    a.learn(env_a, 500)
    b = cvq.Agent.load(a.save(tmp_path / "a"), env_a)
    env_b = copy.deepcopy(env_a)
    a.learn(env_a, 300, reset_num_timesteps=False)
    b.learn(env_b, 300, reset_num_timesteps=False)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.memory.arrays()[0], b.memory.arrays()[0])
    c = copy.deepcopy(a)
    assert len(c.memory) == len(a.memory) and c.memory is not a.memory


def test_agent_rejects_bad_memory_options():
    env = gym.make("Pendulum-v1")
    with pytest.raises(cvq.ArgumentError, match="^replays"):
        cvq.Agent(env, replays=3)
    with pytest.raises(cvq.ArgumentError, match="^memory_size"):
        cvq.Agent(env, memory_size=-1)
    with pytest.raises(TypeError, match="^memory_size"):
        cvq.Agent(env, memory_size=1.5)
    with pytest.raises(cvq.ArgumentError, match="^initial_q"):
        cvq.Agent(env, initial_q=math.inf)
    with pytest.raises(TypeError, match="^initial_q"):
        cvq.Agent(env, initial_q="high")


# -- optimism ----------------------------------------------------------------------------------
def test_optimistic_q_bounds_the_return():
    assert optimistic_q(1.0, 0.9) == pytest.approx(10.0)
    assert optimistic_q(1.0, 0.9, frames_per_update=5) == pytest.approx(50.0)
    assert optimistic_q(-1.0, 0.99, 7) == -1.0  # a cost per frame: one frame, then the end
    assert optimistic_q(0.0, 0.99) == 0.0
    # the bound holds: no discounted sum of per-experience rewards <= k * r_max passes it
    g = np.random.default_rng(0)
    rewards = 5 * g.uniform(-1.0, 1.0, 400)
    assert float(np.sum(rewards * 0.9 ** np.arange(400))) <= optimistic_q(1.0, 0.9, 5)
    for kw, arg in [({"reward_max": math.nan}, "reward_max"), ({"gamma": 1.0}, "gamma"),
                    ({"frames_per_update": 0}, "frames_per_update")]:
        args = {"reward_max": 1.0, "gamma": 0.9, **kw}
        with pytest.raises(cvq.ArgumentError, match=f"^{arg}"):
            optimistic_q(**args)


def test_initial_q_fills_the_table_and_is_saved(tmp_path):
    env = gym.make("MountainCar-v0")
    agent = cvq.Agent(env, state_num=5, initial_q=optimistic_q(0.0, 0.99), seed=0)
    assert np.all(agent.q == 0.0)
    agent = cvq.Agent(env, state_num=5, initial_q=7.5, seed=0)
    assert np.all(agent.q == 7.5)
    assert np.all(cvq.Agent.load(agent.save(tmp_path / "q"), env).q == 7.5)


# -- the interval rule and the recipes ---------------------------------------------------------
def test_interval_rule_follows_the_task_time_scale():
    env = gym.make("MountainCar-v0")
    fine = cvq.Grid(env.observation_space.low, env.observation_space.high, [9, 9])
    coarse = cvq.Grid(env.observation_space.low, env.observation_space.high, [3, 3])
    d_fine, d_coarse = recipes.dwell_frames(env, fine, 1500, 100), recipes.dwell_frames(env, coarse, 1500, 100)
    assert 1 < d_fine < d_coarse  # bigger cells, longer stays
    rule = recipes.interval_for(env, fine, 1500, 100)
    assert rule == {"timing": True, "timeout": int(round(d_fine)) + 2}
    pend = gym.make("Pendulum-v1")  # fast: a cell every frame or two
    assert recipes.interval_for(pend, cvq.Grid(pend.observation_space.low, pend.observation_space.high,
                                               [9, 9, 9]), 500, 100)["timeout"] == 3


def test_recipe_agent_applies_the_family():
    env = gym.make("MountainCar-v0")
    agent = recipes.agent(env, "goal", seed=100, reward_max=-1.0)
    r = recipes.RECIPES["goal"]
    assert (agent.memory_size, agent.replays, agent.gamma) == (r.memory_size, r.replays, r.gamma)
    assert agent.timing and np.all(agent.q == -1.0)
    with pytest.raises(cvq.ArgumentError, match="^reward_max"):
        recipes.agent(env, "goal", seed=100)
    with pytest.raises(cvq.ArgumentError, match="^family"):
        recipes.agent(env, "chase")


# -- the angle wrapper -------------------------------------------------------------------------
def test_angles_from_cos_sin_on_acrobot():
    env = AnglesFromCosSin(gym.make("Acrobot-v1"))
    assert env.pairs == [(0, 1), (2, 3)] and env.observation_space.shape == (4,)
    np.testing.assert_allclose(env.observation_space.low[:2], -np.pi, rtol=1e-6)
    raw = gym.make("Acrobot-v1")
    obs, _ = env.reset(seed=4)
    raw_obs, _ = raw.reset(seed=4)
    theta = raw.unwrapped.state
    np.testing.assert_allclose(obs, [*np.arctan2(np.sin(theta[:2]), np.cos(theta[:2])), *theta[2:]], atol=1e-6)
    np.testing.assert_allclose(obs[2:], raw_obs[4:], atol=1e-6)
    assert env.observation_space.contains(obs)
    assert cvq.Agent(env, seed=0).state_num == [9, 9, 9, 9]


def test_angles_from_cos_sin_explicit_pairs_and_bad_input():
    env = AnglesFromCosSin(gym.make("Pendulum-v1"))
    assert env.observation_space.shape == (2,)
    obs, _ = env.reset(seed=0)
    th, thdot = env.unwrapped.state
    np.testing.assert_allclose(obs, [math.atan2(math.sin(th), math.cos(th)), thdot], atol=1e-6)
    with pytest.raises(cvq.ArgumentError, match="^pairs"):
        AnglesFromCosSin(gym.make("CartPole-v1"))  # no [-1, 1] pair
    with pytest.raises(cvq.ArgumentError, match="^pairs"):
        AnglesFromCosSin(gym.make("Acrobot-v1"), pairs=[(0, 1), (1, 2)])
    with pytest.raises(TypeError, match="^env"):
        AnglesFromCosSin(gym.make("FrozenLake-v1"))


def test_visited_bounds_fill_only_the_unbounded_axes():
    env = gym.make("CartPole-v1")
    low, high = recipes.visited_bounds(env, frames=400, seed=100)
    box = env.observation_space
    assert low[0] == box.low[0] and high[2] == box.high[2]  # finite bounds kept
    assert np.isfinite(low).all() and np.isfinite(high).all() and (low < high).all()
    assert high[1] < 10 and low[3] > -10  # the velocities random actions reach


def test_observation_env_turns_pairs_into_angles_only_for_large_grids():
    assert isinstance(recipes.observation_env(gym.make("Acrobot-v1")), AnglesFromCosSin)  # 9^6
    pend = gym.make("Pendulum-v1")  # 9^3: the pairs stay
    assert recipes.observation_env(pend) is pend
    cart = gym.make("CartPole-v1")  # no pairs
    assert recipes.observation_env(cart, state_num=50) is cart
