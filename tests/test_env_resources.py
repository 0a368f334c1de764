"""cvq/BallChase-v0's resources: closing, vector envs in worker processes, memory over many
resets."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from chase import make
from cvq.envs import ENV_ID, IMAGE_SIZE
from cvq.envs.ball_chase import BallChaseEnv


def test_close_twice_and_use_after_close() -> None:
    env = gym.make(ENV_ID, camera="analytic")
    env.reset(seed=0)
    env.close()
    env.close()
    with pytest.raises(RuntimeError):
        env.unwrapped.step(np.zeros(2, np.float32))


def test_async_vector_env() -> None:
    envs = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="async",
                        vector_kwargs={"context": "fork"}, camera="analytic")
    obs, info = envs.reset(seed=[1, 2])
    assert obs.shape == (2, 2) and obs.dtype == np.float32
    for _ in range(20):
        obs, rew, term, trunc, info = envs.step(np.tile(np.array([0.3, 0.4], np.float32), (2, 1)))
    assert obs.shape == (2, 2) and not np.array_equal(obs[0], obs[1])
    envs.close()
    # rendered, in workers that import everything afresh (no fork of this process's
    # pybullet clients): the same seed gives the same observations in both workers and here
    # ("cvq:" makes gymnasium import cvq, which registers the id, in the fresh worker)
    rendered = gym.vector.AsyncVectorEnv([lambda: gym.make("cvq:" + ENV_ID) for _ in range(2)],
                                         context="forkserver")
    obs, _ = rendered.reset(seed=[5, 5])
    for _ in range(3):
        obs, *_ = rendered.step(np.full((2, 2), 0.5, np.float32))
    rendered.close()
    assert ((obs >= 0) & (obs <= IMAGE_SIZE)).all()
    local = make()
    ref, _ = local.reset(seed=5)
    for _ in range(3):
        ref = local.step(np.full(2, 0.5, np.float32))[0]
    local.close()
    assert obs[0].tobytes() == obs[1].tobytes() == ref.tobytes()


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 2**20


def test_500_resets_do_not_grow_memory() -> None:
    env = make(camera="analytic")
    for seed in range(50):
        env.reset(seed=seed)
        env.step(np.ones(2, np.float32))
    before = _rss_mb()
    for seed in range(500):
        env.reset(seed=seed)
        env.step(np.ones(2, np.float32))
    grown = _rss_mb() - before
    env.close()
    assert grown < 2.0, f"RSS grew {grown:.1f} MB over 500 resets"


def test_rendering_does_not_grow_memory(render_env: BallChaseEnv) -> None:
    for seed in range(20):
        render_env.reset(seed=seed)
    before = _rss_mb()
    for seed in range(150):
        render_env.reset(seed=seed)
    grown = _rss_mb() - before
    assert grown < 2.0, f"RSS grew {grown:.1f} MB over 150 rendered resets"
