"""What the cvq/BallChase-v0 test files share: the env as the tests build it and a seeded run."""
from __future__ import annotations

import gymnasium as gym
import numpy as np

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
