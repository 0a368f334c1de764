"""cvq.Agent in Stable-Baselines3's protocols: predict (PolicyPredictor), learn, callbacks.

The first tests need no SB3: they drive ``predict`` through a copy of SB3's
``type_aliases.PolicyPredictor`` and gymnasium's vector env API. The tests at the end run SB3's
own ``evaluate_policy`` and callbacks (marked ``peers``: skipped without stable-baselines3).
"""
from __future__ import annotations

import inspect
import sys
from typing import Optional, Protocol, Union, runtime_checkable

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
from gymnasium import spaces  # noqa: E402
from gymnasium.vector import AutoresetMode, SyncVectorEnv  # noqa: E402

from cvq.agent import Agent  # noqa: E402
from loops import bounded  # noqa: E402
from reference import RefContinuousQ, RefGrid  # noqa: E402


@runtime_checkable
class PolicyPredictor(Protocol):
    """A copy of ``stable_baselines3.common.type_aliases.PolicyPredictor`` (SB3 2.9)."""

    def predict(
        self,
        observation: Union[np.ndarray, dict[str, np.ndarray]],
        state: Optional[tuple[np.ndarray, ...]] = None,
        episode_start: Optional[np.ndarray] = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, Optional[tuple[np.ndarray, ...]]]: ...


class Walk(gym.Env):
    """1-D walk to the right end: x in [0, 1], x += 0.03 u, reward 1 (terminal) at x >= 0.95.

    Starts in [0, 0.3]; 200 frames per episode. A uniformly random policy almost never
    arrives; pushing right arrives in 22-32 frames. Slow enough for the update timing
    (section 3.3): a state cell of the 9-point grid lasts about 4 frames at full speed."""

    metadata = {"render_modes": []}

    def __init__(self, max_steps: int = 200) -> None:
        self.observation_space = spaces.Box(0.0, 1.0, (1,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.max_steps = max_steps

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = float(self.np_random.uniform(0.0, 0.3))
        self.t = 0
        return np.array([self.x], np.float32), {}

    def step(self, action):
        self.x = float(np.clip(self.x + 0.03 * float(np.asarray(action).reshape(-1)[0]), 0.0, 1.0))
        self.t += 1
        goal = self.x >= 0.95
        return np.array([self.x], np.float32), float(goal), goal, self.t >= self.max_steps and not goal, {}


class Still(gym.Env):
    """The observation never moves; an episode ends with probability 0.05 per frame."""

    metadata = {"render_modes": []}
    observation_space = spaces.Box(0.0, 1.0, (1,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.array([0.3], np.float32), {}

    def step(self, action):
        return np.array([0.3], np.float32), 0.0, bool(self.np_random.random() < 0.05), False, {}


def success_rate(predictor, env, seeds=range(100, 130)) -> float:
    wins = 0
    for s in seeds:
        obs, _ = env.reset(seed=s)
        for _ in bounded(201, "a Walk episode's end"):  # truncated at 200 frames
            obs, _, term, trunc, _ = env.step(predictor.predict(obs, deterministic=True)[0])
            if term or trunc:
                wins += bool(term)
                break
    return wins / len(seeds)


class Random:
    def __init__(self, space, seed):
        self.space = space
        self.space.seed(seed)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.space.sample(), None


def trained(q_seed: int = 0, method: str = "cvq", obs=None, act=None) -> Agent:
    obs = obs or spaces.Box(-1.0, 1.0, (3,), np.float32)
    act = act or spaces.Box(-2.0, 2.0, (1,), np.float32)
    a = Agent(obs, act, state_num=5, action_num=5, method=method, seed=q_seed)
    a.learner.q = np.random.default_rng(q_seed).normal(size=a.q.shape)
    return a


# -- predict: the PolicyPredictor protocol, through gymnasium's vector env API -------------------
ENVS = [("Pendulum-v1", {}), ("MountainCarContinuous-v0", {}), ("cvq/BallChase-v0", {"camera": "analytic"})]


def test_agent_is_a_policy_predictor():
    a = trained()
    assert isinstance(a, PolicyPredictor)
    sig = inspect.signature(a.predict)
    proto = inspect.signature(PolicyPredictor.predict)
    assert list(sig.parameters) == [p for p in proto.parameters if p != "self"]
    for name in ("state", "episode_start"):
        assert sig.parameters[name].default is None


@pytest.mark.parametrize("env_id, kw", ENVS)
@pytest.mark.parametrize("deterministic", [True, False])
def test_predict_through_sync_vector_env(env_id, kw, deterministic):
    venv = SyncVectorEnv([lambda: gym.make(env_id, **kw)] * 3)
    a = Agent(venv.single_observation_space, venv.single_action_space, state_num=5, action_num=3, seed=0)
    a.learner.q = np.random.default_rng(1).normal(size=a.q.shape)
    ref = RefContinuousQ(RefGrid(a.state_grid.points), RefGrid(a.action_grid.points), q=a.q)
    predictor: PolicyPredictor = a
    obs, _ = venv.reset(seed=0)
    state, starts = None, np.ones(venv.num_envs, dtype=bool)
    try:
        for _ in range(25):
            actions, state = predictor.predict(obs, state=state, episode_start=starts, deterministic=deterministic)
            assert state is None
            assert actions.shape == (venv.num_envs, *venv.single_action_space.shape)
            assert actions.dtype == venv.single_action_space.dtype
            assert venv.action_space.contains(actions)
            one, _ = predictor.predict(obs[0], deterministic=deterministic)
            assert one.shape == venv.single_action_space.shape
            assert one.dtype == venv.single_action_space.dtype
            assert venv.single_action_space.contains(one)
            if deterministic:  # a batch row is the single observation's greedy action, eq. 6-7
                np.testing.assert_array_equal(one, actions[0])
                literal = np.array([ref.greedy_action(x) for x in obs])
                np.testing.assert_allclose(actions, literal.astype(actions.dtype), rtol=0, atol=1e-6)
            obs, _, term, trunc, _ = venv.step(actions)
            starts = term | trunc
    finally:
        venv.close()


CARTPOLE_BOUNDS = {"observation_low": [-2.4, -3.0, -0.21, -3.5], "observation_high": [2.4, 3.0, 0.21, 3.5]}


@pytest.mark.parametrize("deterministic", [True, False])
def test_predict_with_a_discrete_action_space_through_sync_vector_env(deterministic):
    """SB3's shapes for a Discrete space: () for one observation, (n_envs,) int64 for a batch;
    the greedy action argmax_j sum_i w_i Q_ij (eq. 5 over the set) from dense weights."""
    venv = SyncVectorEnv([lambda: gym.make("CartPole-v1")] * 3)
    a = Agent(venv, state_num=5, seed=0, **CARTPOLE_BOUNDS)
    a.learner.q = np.random.default_rng(1).normal(size=a.q.shape)
    predictor: PolicyPredictor = a
    obs, _ = venv.reset(seed=0)
    try:
        for _ in range(40):
            actions, state = predictor.predict(obs, episode_start=np.ones(3, bool), deterministic=deterministic)
            assert state is None and actions.shape == (3,) and actions.dtype == np.int64
            assert venv.action_space.contains(actions)
            one, _ = predictor.predict(obs[0], deterministic=deterministic)
            assert one.shape == () and one.dtype == np.int64 and venv.single_action_space.contains(one)
            if deterministic:
                literal = np.argmax(a.state_grid.dense_weights(obs) @ a.q, axis=1)
                np.testing.assert_array_equal(actions, literal)
                assert int(one) == int(actions[0])
            obs, _, _, _, _ = venv.step(actions)
    finally:
        venv.close()


def test_predict_exploration_follows_exploration_rate_and_seed():
    obs = np.random.default_rng(0).uniform(-1, 1, size=(200, 3))
    a, b = trained(), trained()
    a.exploration_rate = b.exploration_rate = 0.0
    np.testing.assert_array_equal(a.predict(obs, deterministic=False)[0], a.predict(obs)[0])
    a.exploration_rate = b.exploration_rate = 1.0
    ra, rb = a.predict(obs, deterministic=False)[0], b.predict(obs, deterministic=False)[0]
    np.testing.assert_array_equal(ra, rb)  # same seed, same draws
    assert np.all(np.abs(ra) <= 2.0) and ra.std() > 0.5  # uniform over [-2, 2], not the greedy
    a.exploration_rate = 0.5
    mixed = a.predict(obs, deterministic=False)[0]
    greedy = a.predict(obs)[0]
    share = float(np.mean(mixed != greedy))
    assert 0.3 < share < 0.7


# -- learn -----------------------------------------------------------------------------------
@pytest.mark.slow  # the vector env's default mode below learns the same task in the fast tier
def test_learn_beats_random_and_returns_the_agent():
    env = Walk()
    a = Agent(env.observation_space, env.action_space, state_num=9, action_num=5, seed=0)
    assert a.learn(env, 20_000) is a
    assert a.num_timesteps == 20_000 and a.exploration_rate == pytest.approx(0.5)
    learned, rand = success_rate(a, Walk()), success_rate(Random(env.action_space, 0), Walk())
    assert rand < 0.1
    assert learned >= 0.9


# the default mode in the fast tier, the others in the slow one
@pytest.mark.parametrize("mode", [m if m == AutoresetMode.NEXT_STEP else pytest.param(m, marks=pytest.mark.slow)
                                  for m in AutoresetMode])
def test_learn_on_a_vector_env_in_every_autoreset_mode(mode):
    venv = SyncVectorEnv([Walk] * 3, autoreset_mode=mode)
    a = Agent(venv.single_observation_space, venv.single_action_space, state_num=9, action_num=5, seed=0)
    a.learn(venv, 20_000)
    venv.close()
    assert 20_000 <= a.num_timesteps < 20_000 + 3
    assert success_rate(a, Walk()) >= 0.9


@pytest.mark.parametrize("env_id, kw", ENVS)
def test_learn_runs_on_the_bench_tasks(env_id, kw):
    env = gym.make(env_id, **kw)
    a = Agent(env.observation_space, env.action_space, state_num=5, action_num=3, seed=0)
    a.learn(env, 300, progress_bar=True)
    env.close()
    assert a.num_timesteps == 300 and a.exploration_rate == pytest.approx(0.5)  # the schedule's end


def test_learn_is_seeded():
    agents = []
    for _ in range(2):
        env = Walk()
        agents.append(Agent(env.observation_space, env.action_space, state_num=9, action_num=5, seed=4).learn(env, 2000))
    np.testing.assert_array_equal(agents[0].q, agents[1].q)
    assert np.any(agents[0].q != 0)


def test_each_sub_env_holds_its_own_action_until_its_own_update_time():
    """Constant observations: only timeouts (every 7 frames) and episode ends open an interval,
    and episodes end at random, different times in each sub-env."""
    venv = SyncVectorEnv([Still] * 3, autoreset_mode=AutoresetMode.SAME_STEP)
    a = Agent(venv.single_observation_space, venv.single_action_space, state_num=3, action_num=3, seed=0,
              timeout=7)
    log = []
    a.learn(venv, 3 * 400, callback=lambda lc, gl: log.append((lc["actions"].copy(), lc["dones"].copy())),
            exploration_fraction=1.0, exploration_final_eps=1.0)
    venv.close()
    acts = np.array([x for x, _ in log])
    dones = np.array([d for _, d in log])
    for i in range(3):
        changed = np.any(acts[1:, i] != acts[:-1, i], axis=1)
        since, allowed = 1, []
        for t in range(len(log) - 1):  # may the action of frame t + 1 differ from frame t's?
            allowed.append(bool(dones[t, i]) or since == 7)
            since = 1 if allowed[-1] else since + 1
        np.testing.assert_array_equal(changed, allowed)
    assert not np.array_equal(dones[:, 0], dones[:, 1])  # the sub-envs' intervals differ


def test_callback_false_stops_and_none_continues():
    env = Walk()
    a = Agent(env.observation_space, env.action_space, seed=0)
    calls = []
    a.learn(env, 1000, callback=lambda lc, gl: calls.append(lc["num_timesteps"]) or len(calls) < 100)
    assert len(calls) == 100 and a.num_timesteps == 100
    a.learn(env, 50, callback=lambda lc, gl: None, reset_num_timesteps=False)
    assert a.num_timesteps == 150


# -- bad input: clear errors, the table unchanged --------------------------------------------
@pytest.mark.parametrize("obs, err, match", [
    (np.zeros(2), ValueError, r"shape \(2,\).*\(3,\)"),
    (np.zeros((4, 2)), ValueError, "shape"),
    (np.zeros((2, 3, 1)), ValueError, "shape"),
    (np.array([0.0, np.nan, 0.0]), ValueError, "not finite"),
    (np.array([[0.0, 0.0, 0.0], [np.inf, 0, 0]]), ValueError, r"not finite.*\[1\]"),
    (np.array(["a", "b", "c"]), TypeError, "numeric"),
    ([None, 1, 2], TypeError, "numeric"),
])
def test_predict_bad_observation(obs, err, match):
    a = trained()
    q = a.q.copy()
    with pytest.raises(err, match=match):
        a.predict(obs)
    with pytest.raises(err, match=match):
        a.predict(obs, deterministic=False)
    np.testing.assert_array_equal(a.q, q)


@pytest.mark.parametrize("total, err", [(0, ValueError), (-5, ValueError), (1.5, TypeError), (True, TypeError),
                                        ("100", TypeError)])
def test_learn_bad_total_timesteps(total, err):
    env = Walk()
    a = Agent(env.observation_space, env.action_space, seed=0)
    a.learner.q = np.ones(a.q.shape)
    with pytest.raises(err, match="total_timesteps"):
        a.learn(env, total)
    np.testing.assert_array_equal(a.q, np.ones(a.q.shape))
    assert a.num_timesteps == 0


def walk_with(**space) -> Walk:
    env = Walk()
    for name, value in space.items():
        setattr(env, name, value)
    return env


@pytest.mark.parametrize("make, err, match", [
    (lambda: gym.make("Pendulum-v1"), ValueError, "observation space has shape"),
    (lambda: walk_with(observation_space=spaces.Box(0.0, 2.0, (1,), np.float32)), ValueError,
     "observation space .* does not match"),
    (lambda: walk_with(action_space=spaces.Box(-2.0, 2.0, (1,), np.float32)), ValueError,
     "action space .* does not match"),
    (lambda: walk_with(action_space=spaces.Box(-1.0, 1.0, (2,), np.float32)), ValueError,
     "action space has shape"),
    (lambda: walk_with(action_space=spaces.Discrete(3)), TypeError, "Box"),
    (lambda: object(), TypeError, "gymnasium env"),
    (lambda: SyncVectorEnv([lambda: gym.make("Pendulum-v1")] * 2), ValueError, "observation space"),
])
def test_learn_env_spaces_must_match(make, err, match):
    env = Walk()
    a = Agent(env.observation_space, env.action_space, seed=0)  # 1-D obs in [0, 1], 1-D action
    a.learner.q = np.ones(a.q.shape)
    other = make()
    with pytest.raises(err, match=match):
        a.learn(other, 100)
    np.testing.assert_array_equal(a.q, np.ones(a.q.shape))
    assert a.num_timesteps == 0


@pytest.mark.parametrize("kw, err", [({"callback": 5}, TypeError), ({"exploration_fraction": 0.0}, ValueError),
                                     ({"exploration_final_eps": 1.5}, ValueError)])
def test_learn_bad_options(kw, err):
    env = Walk()
    a = Agent(env.observation_space, env.action_space, seed=0)
    with pytest.raises(err):
        a.learn(env, 100, **kw)
    assert a.num_timesteps == 0 and not np.any(a.q)


# -- with stable-baselines3 installed --------------------------------------------------------
@pytest.mark.peers
def test_sb3_evaluate_policy_on_a_cvq_agent():
    from stable_baselines3.common import evaluation
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    env = Walk()
    a = Agent(env.observation_space, env.action_space, state_num=9, action_num=5, seed=0).learn(env, 20_000)
    vec = DummyVecEnv([lambda: Monitor(Walk())])
    vec.seed(7)
    rewards, lengths = evaluation.evaluate_policy(a, vec, n_eval_episodes=10, return_episode_rewards=True)
    # the same greedy episodes, by hand: the first reset seeded 7, later ones continue its generator
    plain = Walk()
    obs, _ = plain.reset(seed=7)
    mine = []
    for _ in range(10):
        total, n = 0.0, 0
        for _ in bounded(201, "a Walk episode's end"):
            obs, r, term, trunc, _ = plain.step(a.predict(obs)[0])
            total, n = total + r, n + 1
            if term or trunc:
                mine.append((total, n))
                obs, _ = plain.reset()
                break
    assert list(zip(rewards, lengths)) == mine
    assert np.mean(rewards) >= 0.9


@pytest.mark.peers
def test_sb3_evaluate_policy_with_a_discrete_action_space(fitted_cartpole_agent):
    from stable_baselines3.common import evaluation
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    a = fitted_cartpole_agent
    vec = DummyVecEnv([lambda: Monitor(gym.make("CartPole-v1"))])
    vec.seed(7)
    rewards, lengths = evaluation.evaluate_policy(a, vec, n_eval_episodes=5, return_episode_rewards=True)
    plain = gym.make("CartPole-v1")
    obs, _ = plain.reset(seed=7)
    mine = []
    for _ in range(5):  # the same greedy episodes, by hand
        n = 0
        for _ in bounded(501, "a CartPole episode's end"):  # truncated at 500 frames
            obs, _, term, trunc, _ = plain.step(a.predict(obs)[0])
            n += 1
            if term or trunc:
                mine.append(n)
                obs, _ = plain.reset()
                break
    assert list(lengths) == mine and list(rewards) == [float(n) for n in mine]


@pytest.mark.peers
@pytest.mark.filterwarnings("ignore:Training and eval env are not of the same type")
def test_sb3_callbacks_drive_learn(tmp_path):
    from stable_baselines3.common import callbacks
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    env = Walk()
    a = Agent(env.observation_space, env.action_space, state_num=9, action_num=5, seed=0)
    stop = callbacks.StopTrainingOnMaxEpisodes(max_episodes=20)
    a.learn(env, 100_000, callback=stop)
    assert stop.n_episodes == 20 and a.num_timesteps <= 200 * 20
    before = a.num_timesteps
    ev = callbacks.EvalCallback(DummyVecEnv([lambda: Monitor(Walk())]), n_eval_episodes=3, eval_freq=500, log_path=str(tmp_path),
                                verbose=0)
    a.learn(env, 2000, callback=[ev], reset_num_timesteps=False)
    assert ev.evaluations_timesteps == [before + k * 500 for k in (1, 2, 3, 4)]
    assert np.isfinite(ev.last_mean_reward) and (tmp_path / "evaluations.npz").exists()


# -- SB3's habits: callbacks that save, load(path, env), counters that survive a file ------------
class StandIn:
    """A faithful stand-in for the parts of stable_baselines3.common.callbacks (SB3 2.x) that
    touch the model, written from SB3's documented protocol: a callback gets the model through
    ``init_callback(model)``, reads ``model.num_timesteps``, ``model.get_env()``,
    ``model.logger`` and ``model.get_vec_normalize_env()``; ``CheckpointCallback`` calls
    ``model.save(f"{save_path}/{name_prefix}_{num_timesteps}_steps.zip")`` every ``save_freq``
    calls, ``EvalCallback`` runs the model's ``predict`` on ``n_eval_episodes`` episodes every
    ``eval_freq`` calls and ``model.save(f"{best_model_save_path}/best_model")`` on a new best."""

    class Logger:
        def __init__(self, folder=None, output_formats=()):
            self.records = {}

        def record(self, key, value, exclude=None):
            self.records[key] = value

        def dump(self, step=0):
            pass

    class BaseCallback:
        def __init__(self, verbose: int = 0):
            self.model, self.n_calls, self.num_timesteps, self.verbose = None, 0, 0, verbose
            self.locals, self.globals, self.parent = {}, {}, None

        def init_callback(self, model):
            self.model = model
            self._init_callback()

        @property
        def training_env(self):
            return self.model.get_env()

        @property
        def logger(self):
            return self.model.logger

        def _init_callback(self):
            pass

        def on_training_start(self, locals_, globals_):
            self.locals, self.globals = locals_, globals_
            self.num_timesteps = self.model.num_timesteps
            self._on_training_start()

        def _on_training_start(self):
            pass

        def on_rollout_start(self):
            pass

        def on_step(self) -> bool:
            self.n_calls += 1
            self.num_timesteps = self.model.num_timesteps
            return self._on_step()

        def _on_step(self) -> bool:
            return True

        def on_rollout_end(self):
            pass

        def on_training_end(self):
            pass

        def update_locals(self, locals_):
            self.locals.update(locals_)
            self.update_child_locals(locals_)

        def update_child_locals(self, locals_):
            pass

    def __init__(self):
        base = self.BaseCallback

        class CallbackList(base):
            def __init__(self, callbacks):
                super().__init__()
                assert isinstance(callbacks, list)
                self.callbacks = callbacks

            def _init_callback(self):
                for c in self.callbacks:
                    c.init_callback(self.model)

            def _on_training_start(self):
                for c in self.callbacks:
                    c.on_training_start(self.locals, self.globals)

            def _on_step(self):
                go = True
                for c in self.callbacks:
                    go = c.on_step() and go
                return go

            def on_training_end(self):
                for c in self.callbacks:
                    c.on_training_end()

            def update_child_locals(self, locals_):
                for c in self.callbacks:
                    c.update_locals(locals_)

        class CheckpointCallback(base):
            def __init__(self, save_freq, save_path, name_prefix="rl_model", save_replay_buffer=False,
                         save_vecnormalize=False, verbose=0):
                super().__init__(verbose)
                self.save_freq, self.save_path, self.name_prefix = save_freq, save_path, name_prefix
                self.save_replay_buffer, self.save_vecnormalize = save_replay_buffer, save_vecnormalize

            def _init_callback(self):
                import os
                os.makedirs(self.save_path, exist_ok=True)

            def _on_step(self):
                import os
                if self.n_calls % self.save_freq == 0:
                    self.model.save(os.path.join(self.save_path, f"{self.name_prefix}_{self.num_timesteps}_steps.zip"))
                    if self.save_replay_buffer and getattr(self.model, "replay_buffer", None) is not None:
                        raise AssertionError("the agent has no replay buffer")
                    if self.save_vecnormalize and self.model.get_vec_normalize_env() is not None:
                        raise AssertionError("the agent normalizes nothing")
                return True

        class EvalCallback(base):
            def __init__(self, eval_env, n_eval_episodes=5, eval_freq=10000, log_path=None,
                         best_model_save_path=None, deterministic=True, verbose=1):
                super().__init__(verbose)
                self.eval_env, self.n_eval_episodes, self.eval_freq = eval_env, n_eval_episodes, eval_freq
                self.log_path, self.best_model_save_path, self.deterministic = log_path, best_model_save_path, deterministic
                self.best_mean_reward = self.last_mean_reward = -np.inf
                self.evaluations_timesteps = []

            def _on_step(self):
                import os
                if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
                    assert self.model.get_vec_normalize_env() is None
                    rewards = []
                    for _ in range(self.n_eval_episodes):  # as a VecEnv of one env hands observations
                        obs, _ = self.eval_env.reset()
                        total, done = 0.0, False
                        while not done:
                            act, _ = self.model.predict(obs[None], deterministic=self.deterministic)
                            obs, r, term, trunc, _ = self.eval_env.step(act[0])
                            total, done = total + r, term or trunc
                        rewards.append(total)
                    self.evaluations_timesteps.append(self.num_timesteps)
                    self.last_mean_reward = float(np.mean(rewards))
                    self.logger.record("eval/mean_reward", self.last_mean_reward)
                    if self.last_mean_reward > self.best_mean_reward:
                        if self.best_model_save_path is not None:
                            self.model.save(os.path.join(self.best_model_save_path, "best_model"))
                        self.best_mean_reward = self.last_mean_reward
                return True

        self.CallbackList, self.CheckpointCallback, self.EvalCallback = CallbackList, CheckpointCallback, EvalCallback


@pytest.fixture(params=["stand-in", pytest.param("sb3", marks=pytest.mark.peers)])
def sb3(request, monkeypatch):
    """SB3's callbacks: the stand-in (with stand-in modules for what the agent imports from SB3,
    when SB3 is absent), or SB3 itself (skipped without it)."""
    if request.param == "sb3":
        callbacks = pytest.importorskip("stable_baselines3.common.callbacks")
        return callbacks
    standin = StandIn()
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        import types

        for name, attrs in (("stable_baselines3", {}), ("stable_baselines3.common", {}),
                            ("stable_baselines3.common.logger", {"Logger": StandIn.Logger}),
                            ("stable_baselines3.common.callbacks", {"CallbackList": standin.CallbackList})):
            module = types.ModuleType(name)
            module.__dict__.update(attrs)
            monkeypatch.setitem(sys.modules, name, module)
    return standin


def _eval_env(sb3):
    if isinstance(sb3, StandIn):
        return Walk()
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv
    return DummyVecEnv([lambda: Monitor(Walk())])


def _rates(sb3):
    class Rates(sb3.BaseCallback):
        """The exploration rate each frame was chosen with, and the frame count after it."""

        def __init__(self):
            super().__init__()
            self.seen = []

        def _on_step(self):
            self.seen.append((self.model.num_timesteps, self.model.exploration_rate))
            return True
    return Rates()


def test_checkpoint_callback_writes_the_names_sb3_gives_and_load_reads_them(tmp_path, sb3):
    import zipfile

    env = Walk()
    a = Agent(env, state_num=9, action_num=5, seed=0)
    a.learn(env, 3000, callback=sb3.CheckpointCallback(save_freq=1000, save_path=str(tmp_path), verbose=0))
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["rl_model_1000_steps.zip", "rl_model_2000_steps.zip", "rl_model_3000_steps.zip"]
    for k, name in ((1, names[0]), (3, names[2])):
        assert zipfile.is_zipfile(tmp_path / name)  # an .npz archive is a zip file
        with np.load(tmp_path / name) as z:
            assert str(z["format"]) == "cvq.agent"
        b = Agent.load(tmp_path / name, env)
        assert b.num_timesteps == 1000 * k and b.exploration_schedule == a.exploration_schedule
    last = Agent.load(tmp_path / names[2])
    np.testing.assert_array_equal(last.q, a.q)
    assert last.exploration_rate == pytest.approx(a.exploration_rate, abs=1e-3)  # the last frame's rate
    assert last.action_space == env.action_space


@pytest.mark.filterwarnings("ignore:Training and eval env are not of the same type")
def test_eval_callback_in_a_callback_list_saves_the_best_model(tmp_path, sb3):
    env = Walk()
    a = Agent(env, state_num=9, action_num=5, seed=0)
    ev = sb3.EvalCallback(_eval_env(sb3), n_eval_episodes=2, eval_freq=500, best_model_save_path=str(tmp_path),
                          verbose=0)
    ck = sb3.CheckpointCallback(save_freq=1000, save_path=str(tmp_path / "ck"))
    a.learn(env, 2000, callback=sb3.CallbackList([ck, ev]))
    assert ev.evaluations_timesteps == [500, 1000, 1500, 2000]
    best = Agent.load(tmp_path / "best_model")  # saved without a suffix: .npz added, and found again
    assert (tmp_path / "best_model.npz").exists() and best.num_timesteps in ev.evaluations_timesteps
    assert sorted(p.name for p in (tmp_path / "ck").iterdir()) == ["rl_model_1000_steps.zip",
                                                                    "rl_model_2000_steps.zip"]


def test_learning_goes_on_from_a_checkpoint_where_it_stopped(tmp_path, sb3):
    """A run of 2000 frames, and the same run stopped at 1000, loaded from its checkpoint and
    continued with reset_num_timesteps=False: the same frame counts and exploration rates."""
    env = Walk()
    whole, rates = Agent(env, state_num=9, action_num=5, seed=0), _rates(sb3)
    whole.learn(env, 2000, callback=sb3.CallbackList(
        [rates, sb3.CheckpointCallback(save_freq=1000, save_path=str(tmp_path))]),
        exploration_final_eps=0.1, exploration_fraction=0.8)
    resumed = Agent.load(tmp_path / "rl_model_1000_steps.zip", env=Walk())
    assert resumed.num_timesteps == 1000
    assert resumed.exploration_rate == pytest.approx(rates.seen[999][1], abs=1e-3)
    again = _rates(sb3)
    resumed.learn(Walk(), 1000, callback=again, reset_num_timesteps=False)  # the saved schedule
    assert again.seen == rates.seen[1000:] and resumed.num_timesteps == 2000
    assert resumed.exploration_rate == whole.exploration_rate == pytest.approx(0.1)
    fresh = _rates(sb3)
    resumed.learn(Walk(), 100, callback=fresh)  # SB3's default: the count and schedule start again
    assert fresh.seen[0] == (1, 1.0) and resumed.num_timesteps == 100


def test_load_takes_an_env_and_checks_it_against_the_saved_spaces(tmp_path):
    env = Walk()
    path = Agent(env, state_num=5, seed=0).learn(env, 500).save(tmp_path / "a.zip")
    assert path == tmp_path / "a.zip"
    b = Agent.load(path, env=SyncVectorEnv([Walk] * 2))
    assert b.observation_space == env.observation_space and b.num_timesteps == 500
    b.learn(SyncVectorEnv([Walk] * 2), 100, reset_num_timesteps=False)
    assert 600 <= b.num_timesteps < 602
    with pytest.raises(ValueError, match="observation space .* is not the one the agent was saved with"):
        Agent.load(path, env=walk_with(observation_space=spaces.Box(0.0, 2.0, (1,), np.float32)))
    with pytest.raises(TypeError, match="action space .* is not of the kind"):
        Agent.load(path, env=walk_with(action_space=spaces.Discrete(3)))
    with pytest.raises(TypeError, match="env must be a gymnasium env"):
        Agent.load(path, env=3)


def test_learn_and_load_return_the_agents_own_type():
    import typing

    class Mine(Agent):
        pass

    for fn, bound in ((Agent.learn, "SB3Protocol"), (Agent.load, "Agent")):
        ret = typing.get_type_hints(fn)["return"]
        assert isinstance(ret, typing.TypeVar) and ret.__bound__.__forward_arg__ == bound, (fn, ret)
    env = Walk()
    assert type(Mine(env, seed=0).learn(env, 10)) is Mine
