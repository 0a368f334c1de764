"""Gymnasium environments of cvq: ``cvq/BallChase-v0`` (paper section 4.1) and
``cvq/BallShoot-v0`` (docs/shoot.md).

The constants every user of the env shares live here: ``ENV_ID``, ``MAX_EPISODE_STEPS``,
``IMAGE_SIZE`` (width, height) = (256, 220) of the robot's camera image, and ``GOAL`` =
(128.0, 110.0), the image centre, where the task wants the ball's centroid; BallShoot's
``SHOOT_ENV_ID`` and ``SHOOT_MAX_EPISODE_STEPS``.
"""
from __future__ import annotations

import gymnasium

from cvq.envs.camera import DEFAULT_CAMERA

ENV_ID = "cvq/BallChase-v0"
SHOOT_ENV_ID = "cvq/BallShoot-v0"
#: BallShoot's frame limit (20 s)
SHOOT_MAX_EPISODE_STEPS = 600
#: the env's ``camera`` argument: rendered and segmented, or the camera model's projection
CAMERA_MODES: tuple[str, ...] = ("render", "analytic")
#: the env's ``observation`` argument
OBSERVATION_MODES: tuple[str, ...] = ("centroid", "image", "both")
MAX_EPISODE_STEPS = 400
#: the goal centroid (x, y) in pixels, (128.0, 110.0): the image centre (the camera's
#: principal point), where a ball about 0.5 m ahead images
GOAL: tuple[float, float] = (DEFAULT_CAMERA.cx, DEFAULT_CAMERA.cy)
#: the camera image (width, height) in pixels, (256, 220)
IMAGE_SIZE: tuple[int, int] = (DEFAULT_CAMERA.width, DEFAULT_CAMERA.height)

__all__ = ["CAMERA_MODES", "ENV_ID", "SHOOT_ENV_ID", "SHOOT_MAX_EPISODE_STEPS", "GOAL", "OBSERVATION_MODES", "IMAGE_SIZE", "MAX_EPISODE_STEPS", "register_envs"]


def register_envs() -> None:
    """Register ``cvq/BallChase-v0`` and ``cvq/BallShoot-v0`` with gymnasium; calling it
    again is a no-op."""
    for env_id, entry_point, steps in (
            (ENV_ID, "cvq.envs.ball_chase:BallChaseEnv", MAX_EPISODE_STEPS),
            (SHOOT_ENV_ID, "cvq.envs.ball_shoot:BallShootEnv", SHOOT_MAX_EPISODE_STEPS)):
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point, max_episode_steps=steps)
