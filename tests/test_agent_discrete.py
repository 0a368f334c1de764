"""cvq.Agent and cvq.data.collect with a gymnasium Discrete action space (issue 17): the action
set Grid.discrete(n), integer actions in SB3's shapes, learning, files; simplex state grids;
unbounded observations."""
from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
from gymnasium import spaces  # noqa: E402
from gymnasium.vector import SyncVectorEnv  # noqa: E402

import cvq  # noqa: E402
from cvq import refinement  # noqa: E402
from cvq.agent import Agent  # noqa: E402
from cvq.data import collect, np_random  # noqa: E402
from loops import bounded  # noqa: E402

# CartPole-v1's velocities (axes 1 and 3) are unbounded: bounds that cover what the task visits
LOW, HIGH = [-2.4, -3.0, -0.21, -3.5], [2.4, 3.0, 0.21, 3.5]
BOUNDS = {"observation_low": LOW, "observation_high": HIGH}
OBS = spaces.Box(-1.0, 1.0, (2,), np.float32)


def cartpole_agent(**kw) -> Agent:
    args = {"state_num": 5, "seed": 0, **BOUNDS, **kw}
    return Agent(gym.make("CartPole-v1"), **args)


def random_q(a: Agent, seed: int = 1) -> Agent:
    a.learner.q = np.random.default_rng(seed).normal(size=a.q.shape)
    return a


def literal_greedy(a: Agent, obs: np.ndarray) -> np.ndarray:
    """argmax_j sum_i w_i Q_ij (eq. 5 maximised over the set), from the dense weights."""
    return np.argmax(a.state_grid.dense_weights(np.atleast_2d(obs)) @ a.q, axis=1)


class Chain(gym.Env):
    """x in [0, 1]; Discrete(3, start=-1): x += 0.05 a; reward 1 (terminal) at x >= 0.95."""

    metadata = {"render_modes": []}
    observation_space = spaces.Box(0.0, 1.0, (1,), np.float32)
    action_space = spaces.Discrete(3, start=-1)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.t = float(self.np_random.uniform(0.0, 0.3)), 0
        return np.array([self.x], np.float32), {}

    def step(self, action):
        assert self.action_space.contains(action), action
        self.x = float(np.clip(self.x + 0.05 * int(action), 0.0, 1.0))
        self.t += 1
        goal = self.x >= 0.95
        return np.array([self.x], np.float32), float(goal), goal, self.t >= 100 and not goal, {}


# -- construction -----------------------------------------------------------------------------
def test_a_discrete_space_is_the_action_set():
    a = cartpole_agent()
    assert a.action_grid == cvq.Grid.discrete(2) and a.discrete and a.action_num == [2]
    assert a.q.shape == (5 ** 4, 2) and a.state_grid.shape == (5, 5, 5, 5)
    np.testing.assert_allclose(a.state_grid.high, HIGH)
    assert repr(a).startswith("Agent(method='cvq', state_num=[5, 5, 5, 5], action_space=Discrete(2), ")
    assert "start=-1" in repr(Agent(Chain(), seed=0))
    tab = cartpole_agent(method="tabular")
    assert isinstance(tab.learner, cvq.TabularQ) and tab.action_grid.is_discrete
    assert not Agent(OBS, spaces.Box(-1, 1, (1,))).discrete


@pytest.mark.parametrize("kw, name", [({"action_num": 2}, "action_num"), ({"action_num": [3]}, "action_num"),
                                      ({"action_low": [0]}, "action_low"), ({"action_high": [1]}, "action_high")])
def test_grid_arguments_beside_a_discrete_space_are_an_error(kw, name):
    with pytest.raises(ValueError, match=rf"^{name}: the action space Discrete\(2\) is a discrete set"):
        cartpole_agent(**kw)


def test_unbounded_axes_are_named_with_the_recipe():
    env = gym.make("CartPole-v1")
    with pytest.raises(ValueError) as e:
        Agent(env)
    msg = str(e.value)
    assert msg.startswith("observation axes 1 and 3 are unbounded")
    assert "observation_low=" in msg and "observation_high=" in msg and "clamped" in msg
    box = spaces.Box(np.array([0, -np.inf, 0], np.float32), np.array([1, 1, 1], np.float32))
    with pytest.raises(ValueError, match="^observation axis 1 is unbounded"):
        Agent(box, spaces.Discrete(2))
    wide = spaces.Box(-np.inf, np.inf, (3,), np.float32)
    with pytest.raises(ValueError, match="^observation axes 0, 1 and 2 are unbounded"):
        Agent(wide, spaces.Discrete(2))
    with pytest.raises(ValueError, match="^action axis 0 is unbounded"):
        Agent(OBS, spaces.Box(-np.inf, 1.0, (1,), np.float32))


def test_inputs_outside_the_bounds_are_clamped_to_the_box():
    a = random_q(cartpole_agent())
    far = np.array([[0.1, 40.0, -0.05, -80.0], [-9.0, 0.0, 0.3, 0.0]])
    edge = np.clip(far, LOW, HIGH)
    np.testing.assert_array_equal(a.greedy(far), a.greedy(edge))
    np.testing.assert_array_equal(a.learner.max_q(far), a.learner.max_q(edge))


# -- acting: shapes, dtypes, the one generator --------------------------------------------------
def test_act_greedy_and_predict_give_ints_in_sb3_shapes():
    a = random_q(cartpole_agent())
    env = gym.make("CartPole-v1")
    obs, _ = env.reset(seed=0)
    batch = np.array([env.reset(seed=s)[0] for s in range(7)]) * 3
    for act in (a.act(obs), a.act(obs, explore=True), a.predict(obs)[0], a.predict(obs, deterministic=False)[0]):
        assert isinstance(act, np.ndarray) and act.shape == () and act.dtype == np.int64
        assert env.action_space.contains(act)
    for acts in (a.predict(batch)[0], a.predict(batch, deterministic=False)[0], a.greedy(batch)):
        assert acts.shape == (7,) and acts.dtype == np.int64 and set(acts.tolist()) <= {0, 1}
    np.testing.assert_array_equal(a.predict(batch)[0], literal_greedy(a, batch))
    np.testing.assert_array_equal(a.greedy(batch), literal_greedy(a, batch))
    assert int(a.act(batch[3])) == int(literal_greedy(a, batch[3])[0]) == int(a.predict(batch[3])[0])
    assert a.predict(batch[:1])[0].shape == (1,)


def test_random_actions_are_integer_draws_of_the_agents_generator():
    a = cartpole_agent(seed=3)
    obs = np.zeros((500, 4))
    a.exploration_rate = 1.0
    drawn = a.predict(obs, deterministic=False)[0]
    np.testing.assert_array_equal(drawn, np_random(3).integers(2, size=(500, 1))[:, 0])
    assert 0.4 < drawn.mean() < 0.6
    b = Agent(Chain(), seed=3)
    b.exploration_rate = 1.0
    draws = b.predict(np.zeros((300, 1)), deterministic=False)[0]
    assert set(draws.tolist()) == {-1, 0, 1}  # start honoured
    singles = [int(cartpole_agent(seed=5).act(obs[0], explore=True)) for _ in range(2)]
    assert singles[0] == singles[1]


def test_start_is_honoured_everywhere():
    a = random_q(Agent(Chain(), state_num=9, seed=0))
    x = np.linspace(0, 1, 11).reshape(-1, 1)
    np.testing.assert_array_equal(a.predict(x)[0], literal_greedy(a, x) - 1)
    np.testing.assert_array_equal(a.greedy(x), literal_greedy(a, x) - 1)
    assert Chain.action_space.contains(a.act(x[2]))
    data = collect(Chain(), 3000, seed=0, timing=False)
    assert set(np.unique(data.u).tolist()) == {-1.0, 0.0, 1.0}  # the env's actions
    b = Agent(Chain(), state_num=9, seed=0, timing=False)
    b.fit(data)
    literal = cvq.ContinuousQ(b.state_grid, cvq.Grid.discrete(3), b.alpha, b.gamma)
    literal.fit_until_stable(data.x, data.u + 1, data.r, data.x_next, data.terminal)
    np.testing.assert_array_equal(b.q, literal.q)


def test_held_action_is_the_env_action():
    a = random_q(Agent(Chain(), state_num=9, seed=0, timeout=5))
    assert a.observe([0.1], -1, 0.0, [0.1], False) is None  # the interval opens with action -1
    for _ in range(3):
        held = a.act([0.5])
        assert held.shape == () and held.dtype == np.int64 and int(held) == -1


@pytest.mark.parametrize("bad", [3, -2, 0.5, "1", None, np.array([0, 1]), True])
def test_observe_refuses_actions_outside_the_space_and_records_nothing(bad):
    a = Agent(Chain(), state_num=9, seed=0, timing=False)
    with pytest.raises(ValueError, match=r"^action: expected one action of Discrete\(3, start=-1\)"):
        a.observe([0.1], bad, 1.0, [0.2], False)
    assert not np.any(a.q) and not a._segmenter.holding
    assert a.observe([0.1], np.int64(1), 1.0, [0.2], True) is not None and np.any(a.q)


# -- learning ---------------------------------------------------------------------------------
def success_rate(agent, seeds=range(100, 120)) -> float:
    env, wins = Chain(), 0
    for s in seeds:
        obs, _ = env.reset(seed=s)
        for _ in bounded(101, "a Chain episode's end"):  # truncated at 100 frames
            obs, _, term, trunc, _ = env.step(agent.predict(obs)[0])
            if term or trunc:
                wins += bool(term)
                break
    return wins / len(seeds)


def pole_up(policy, seeds) -> float:
    """Mean length of CartPole-v1 episodes (at most 500 frames) on seeded starts."""
    env, lengths = gym.make("CartPole-v1"), []
    for s in seeds:
        obs, _ = env.reset(seed=s)
        for t in range(1, 501):
            obs, _, term, trunc, _ = env.step(policy(obs))
            if term or trunc:
                break
        lengths.append(t)
    return float(np.mean(lengths))


def test_cartpole_offline_from_random_data_keeps_the_pole_up(fitted_cartpole_agent):
    """Fitted offline on 10k frames of random actions. Measured with this protocol on seeds
    100-109 (evaluation starts 1000 + 10 seed ...): mean length 298, lowest 185; random actions
    23 (200 episodes). The threshold, 100, was set from those before running seed 0."""
    a = fitted_cartpole_agent
    space = gym.make("CartPole-v1").action_space
    space.seed(0)
    starts = range(1000, 1010)
    assert pole_up(lambda o: space.sample(), starts) < 40
    assert pole_up(lambda o: a.predict(o)[0], starts) >= 100


def test_learn_on_a_vector_env_with_discrete_actions():
    venv = SyncVectorEnv([Chain] * 3)
    a = Agent(venv, state_num=9, seed=0)
    before = success_rate(a)  # all-zero table: the greedy action is the lowest, -1
    a.learn(venv, 15_000)
    venv.close()
    assert 15_000 <= a.num_timesteps < 15_000 + 3
    assert before == 0.0 and success_rate(a) >= 0.9
    with pytest.raises(ValueError, match="does not match"):
        a.learn(SyncVectorEnv([lambda: ChainOf(4)] * 2), 10)
    with pytest.raises(TypeError, match="must be a gymnasium Discrete"):
        a.learn(SyncVectorEnv([lambda: ChainOf(spaces.Box(-1, 1, (1,)))]), 10)
    with pytest.raises(TypeError, match="must be a gymnasium Box"):
        Agent(gym.make("CartPole-v1").observation_space, spaces.Box(-1, 1, (1,)), seed=0,
              **BOUNDS).learn(gym.make("CartPole-v1"), 10)


def test_learn_callbacks_see_the_env_actions():
    venv = SyncVectorEnv([Chain] * 2)
    seen = []
    Agent(venv, state_num=9, seed=0).learn(venv, 200, callback=lambda lc, gl: seen.append(lc["actions"]))
    venv.close()
    assert len(seen) == 100 and all(s.shape == (2,) and s.dtype == np.int64 for s in seen)
    assert set(np.concatenate(seen).tolist()) == {-1, 0, 1}


def ChainOf(space):
    env = Chain()
    env.action_space = spaces.Discrete(space) if isinstance(space, int) else space
    return env


def test_learn_is_seeded():
    qs = [Agent(Chain(), state_num=9, seed=4).learn(Chain(), 3000).q for _ in range(2)]
    np.testing.assert_array_equal(qs[0], qs[1])
    assert np.any(qs[0])


# -- collect ----------------------------------------------------------------------------------
def test_collect_on_a_discrete_action_space():
    env = gym.make("CartPole-v1")
    grid = cvq.Grid(LOW, HIGH, 5)
    data = collect(env, 4000, seed=0, state_grid=grid)
    assert data.u.shape == (len(data), 1) and data.u.dtype == np.float64 and len(data) > 100
    assert set(np.unique(data.u).tolist()) == {0.0, 1.0}
    again = collect(env, 4000, seed=0, state_grid=grid)
    np.testing.assert_array_equal(data.u, again.u)
    np.testing.assert_array_equal(data.x, again.x)
    rep = collect(env, 4000, seed=0, state_grid=grid, explore="representative", action_grid=cvq.Grid.discrete(2))
    np.testing.assert_array_equal(rep.u, data.u)  # the same draw
    every = collect(env, 500, seed=1, timing=False)
    assert len(every) == 500 and 0.35 < every.u.mean() < 0.65
    with pytest.raises(ValueError, match="action_grid"):
        collect(env, 10, seed=0, timing=False, explore="representative", action_grid=cvq.Grid.discrete(3))


# -- refinement -------------------------------------------------------------------------------
def test_discontinuity_between_two_discrete_actions_is_one():
    a = Agent(spaces.Box(0.0, 1.0, (1,)), spaces.Discrete(3), state_num=4, seed=0)
    a.learner.q = np.array([[1.0, 0, 0], [1.0, 0, 0], [0, 0, 1.0], [0, 1.0, 0]])  # best: 0, 0, 2, 1
    d = refinement.discontinuities(a.learner)
    np.testing.assert_array_equal(d.best, [0, 0, 2, 1])
    np.testing.assert_array_equal(d.distance, [0.0, 1.0, 1.0])  # 2 is no nearer to 1 than to 0
    np.testing.assert_array_equal(d.discontinuous(1.0), [False, True, True])
    data = (np.random.default_rng(0).uniform(0, 1, (400, 1)),) + (np.zeros((400, 1)), np.zeros(400),
                                                                  np.zeros((400, 1)), np.zeros(400, bool))
    for threshold, inserted in ((1.0, True), (1.01, False)):
        grid, report = refinement.refine_grid(a.learner, data, threshold=threshold)
        assert bool(report["insertions"]) == inserted and (len(grid) > 4) == inserted


def test_agent_refine_with_discrete_actions_and_a_simplex_grid():
    env = gym.make("CartPole-v1")
    a = cartpole_agent(state_num=3, interpolation="simplex", timing=False)
    data = collect(env, 6000, seed=0, timing=False)
    h = a.refine(data, rounds=1, max_sweeps=40)
    assert h["refine"]["rounds"][0]["discontinuous_edges"] > 0 and h["refine"]["rounds"][0]["insertions"]
    assert len(a.state_grid) > 3 ** 4 and a.interpolation == "simplex" and a.discrete
    assert a.predict(data.x[:5])[0].dtype == np.int64


# -- pickling -----------------------------------------------------------------------------
@pytest.mark.parametrize("interpolation", ["multilinear", "simplex"])
def test_pickle_and_deepcopy_round_trip(interpolation):
    a = Agent(Chain(), state_num=9, seed=0, interpolation=interpolation).learn(Chain(), 2000)
    x = np.linspace(0, 1, 23).reshape(-1, 1)
    for b in (pickle.loads(pickle.dumps(a)), copy.deepcopy(a)):
        assert b.discrete and b.interpolation == interpolation and repr(b) == repr(a)
        np.testing.assert_array_equal(b.q, a.q)
        np.testing.assert_array_equal(b.predict(x)[0], a.predict(x)[0])
        one = b.predict(x[4])[0]
        assert one.shape == () and one.dtype == np.int64 and Chain.action_space.contains(one)
        assert b.np_random.bit_generator.state == a.np_random.bit_generator.state


def test_load_refuses_an_action_space_of_another_kind(tmp_path):
    chain = Agent(Chain(), state_num=3, seed=0).save(tmp_path / "chain")
    box = Agent(OBS, spaces.Box(-1, 1, (1,)), state_num=3).save(tmp_path / "box")
    with pytest.raises(ValueError, match=r"load: the action space Discrete\(3\) is not the one the agent was saved"):
        Agent.load(chain, action_space=spaces.Discrete(3))
    with pytest.raises(TypeError, match="load: the action space Box.* is not of the kind the agent was saved with"):
        Agent.load(chain, action_space=spaces.Box(-1, 1, (1,)))
    with pytest.raises(TypeError, match="load: the action space Discrete.* is not of the kind"):
        Agent.load(box, observation_space=OBS, action_space=spaces.Discrete(3))
    # saved without spaces (built from bounds): the grids decide
    bare = Agent(observation_low=[0.0], observation_high=[1.0], action_low=[-1.0], action_high=[1.0],
                 state_num=3).save(tmp_path / "bare")
    with pytest.raises(TypeError, match="load: action_space: Discrete.*a grid over a Box"):
        Agent.load(bare, action_space=spaces.Discrete(3))
    with pytest.raises(ValueError, match="load: the observation space .* has 2 values; the agent's observation grid has 1"):
        Agent.load(bare, observation_space=spaces.Box(0, 1, (2,)))
    assert Agent.load(bare, observation_space=spaces.Box(0, 1, (1,))).observation_space == spaces.Box(0, 1, (1,))


def test_simplex_state_grid_through_fit_and_repr():
    a = Agent(OBS, spaces.Box(-1, 1, (1,)), state_num=5, interpolation="simplex", seed=0, timing=False)
    assert a.state_grid.interpolation == "simplex" and repr(a).endswith(", interpolation='simplex')")
    assert "interpolation" not in repr(Agent(OBS, spaces.Box(-1, 1, (1,))))
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (300, 2))
    data = (X, rng.uniform(-1, 1, (300, 1)), rng.normal(size=300), np.clip(X + 0.1, -1, 1), np.zeros(300, bool))
    a.fit(data, max_sweeps=5)
    literal = cvq.ContinuousQ(cvq.Grid(OBS.low, OBS.high, 5, interpolation="simplex"), a.action_grid, 0.2, 0.9)
    literal.fit_until_stable(*data, max_sweeps=5)
    np.testing.assert_array_equal(a.q, literal.q)
