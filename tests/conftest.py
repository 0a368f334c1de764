"""What several test files share: the envs, one small data set and the agent fitted on it, and
the two markers (``slow``, ``peers``; registered in pyproject.toml).

The session-scoped objects are built once per test process (once per xdist worker) and shared:
a test reads them and never changes them (``copy.deepcopy`` one to change it).
"""
from __future__ import annotations

import importlib.util

import gymnasium as gym
import pytest

from cvq.agent import Agent
from cvq.data import Dataset, collect
from cvq.envs.ball_chase import BallChaseEnv

# CartPole-v1's velocities (axes 1 and 3) are unbounded: bounds that cover what the task visits.
CARTPOLE_BOUNDS = {"observation_low": [-2.4, -3.0, -0.21, -3.5],
                   "observation_high": [2.4, 3.0, 0.21, 3.5]}


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    no_sb3 = importlib.util.find_spec("stable_baselines3") is None
    for item in items:
        if no_sb3 and item.get_closest_marker("peers"):
            item.add_marker(pytest.mark.skip(reason="needs stable-baselines3 (pip install -e '.[peers]')"))


# -- envs --------------------------------------------------------------------------------------
# Module-scoped: a test file's tests share one env, which no other file's tests have stepped.
@pytest.fixture(scope="module")
def render_env():
    env = BallChaseEnv(camera="render")
    yield env
    env.close()


@pytest.fixture(scope="module")
def analytic_env():
    env = BallChaseEnv(camera="analytic")
    yield env
    env.close()


# -- one small data set and the agent fitted on it ---------------------------------------------
@pytest.fixture(scope="session")
def cartpole_data() -> Dataset:
    """10,000 frames of uniformly random actions on CartPole-v1 (seed 0), every frame an
    experience."""
    env = gym.make("CartPole-v1")
    data = collect(env, 10_000, seed=0, timing=False)
    env.close()
    return data


@pytest.fixture(scope="session")
def fitted_cartpole_agent(cartpole_data: Dataset) -> Agent:
    """A cvq agent with CartPole's Discrete(2) actions, 5 points per state axis, gamma 0.95,
    fitted offline (at most 100 sweeps) on ``cartpole_data``."""
    env = gym.make("CartPole-v1")
    agent = Agent(env, state_num=5, gamma=0.95, seed=0, timing=False, **CARTPOLE_BOUNDS)
    env.close()
    agent.fit(cartpole_data, max_sweeps=100)
    return agent
