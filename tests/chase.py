"""What the env test files share: BallChase as the tests build it, a seeded run, and gymnasium's
env checker with the warnings it gives."""
from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env

from cvq.envs.ball_chase import BallChaseEnv


def make(**kwargs) -> BallChaseEnv:
    return BallChaseEnv(**kwargs)


def run(env: gym.Env, seed: int, n: int) -> list[np.ndarray]:
    """The observations of a seeded episode of ``n`` random actions (fewer if it ends)."""
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [np.copy(obs)]
    for _ in range(n):
        obs, _, term, _, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        out.append(np.copy(obs))
        if term:
            break
    return out


def check_env_warnings(env: gym.Env) -> list[str]:
    """gymnasium's ``check_env`` on ``env``: the warnings it gives, but the one that says no
    render mode beyond the one the env was built with was tried."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    return [str(w.message) for w in caught if "alternative render modes" not in str(w.message)]
