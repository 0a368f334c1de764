"""Gymnasium environments of cvq: ``cvq/BallChase-v0`` (paper section 4.1)."""
from __future__ import annotations

import gymnasium

ENV_ID = "cvq/BallChase-v0"
MAX_EPISODE_STEPS = 400

__all__ = ["ENV_ID", "MAX_EPISODE_STEPS", "register_envs"]


def register_envs() -> None:
    """Register ``cvq/BallChase-v0`` with gymnasium; calling it again is a no-op."""
    if ENV_ID in gymnasium.registry:
        return
    gymnasium.register(
        id=ENV_ID,
        entry_point="cvq.envs.ball_chase:BallChaseEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
    )
