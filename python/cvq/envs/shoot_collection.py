"""BallShoot-v0's recommended collection: random held actions with Learning from Easy Missions.

Asada et al. (1996) made their robot learn to shoot from easy missions first (the ball just in
front of the goal) and harder ones later, which made learning time nearly linear in the number of
states instead of exponential: a random walk from a hard start almost never scores, so without
easy starts the goal's reward has nothing to flow back from. Here learning is offline replay of
random experience, so the missions' order is a schedule over the *collection*: episode by episode,
the start difficulty (``reset(options={"difficulty": d})``) ramps from 0 to 1 over the first
``ramp_frames`` frames, and stays at 1 after them. A share ``revisit`` of the episodes draws its
difficulty uniform in [0, the ramp's current value] instead, so that the easy missions already
passed keep being seen (Asada's robot also went on meeting easy situations). A mission is short:
a collection episode is cut after ``episode_frames`` frames (random torques from an easy start
score within a few seconds or not at all), so that the budget holds many starts.
"""
from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass
from typing import Any, Dict, Iterator, Optional

import gymnasium
import numpy as np

from cvq.collection import CollectionSpec, Explore

__all__ = ["BallShootCollection", "EasyMissions"]


class EasyMissions(gymnasium.Wrapper):
    """The LEM schedule: every reset without options gets ``{"difficulty": d}``, ``d`` the ramp's
    value at the frames stepped so far (0 to 1 over ``ramp_frames``), or, with probability
    ``revisit``, uniform in [0, that value]. ``ramp_frames=0``: no schedule (the env's own uniform
    difficulty). Episodes are truncated after ``episode_frames`` frames (None: the env's limit).
    Seeded by ``seed`` (its own generator, apart from the env's and the actions')."""

    def __init__(self, env: gymnasium.Env, ramp_frames: int, revisit: float, seed: int,
                 episode_frames: Optional[int] = None):
        super().__init__(env)
        self.ramp_frames, self.revisit = int(ramp_frames), float(revisit)
        self.episode_frames = episode_frames
        self.frames = self._episode = 0
        self.difficulties: list = []
        self._rng = np.random.default_rng((int(seed), 23))

    def difficulty(self) -> float:
        """The next episode's start difficulty (draws from the schedule's generator)."""
        ramp = min(1.0, self.frames / self.ramp_frames)
        u = self._rng.random()
        return float(self._rng.uniform(0.0, ramp)) if u < self.revisit else ramp

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None):
        self._episode = 0
        if options is None and self.ramp_frames > 0:
            options = {"difficulty": self.difficulty()}
            self.difficulties.append(options["difficulty"])
        return self.env.reset(seed=seed, options=options)

    def step(self, action: Any):
        self.frames += 1
        self._episode += 1
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self.episode_frames is not None and self._episode >= self.episode_frames:
            truncated = True
        return obs, reward, terminated, truncated, info


def _share(name: str, value: Any) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or not 0.0 <= value <= 1.0:
        raise ValueError(f"collection: {name} must be a share in [0, 1], got {value!r}")
    return float(value)


@dataclass(frozen=True)
class BallShootCollection(CollectionSpec):
    """How to explore ``cvq/BallShoot-v0`` for offline replay (``cvq reproduce --task shoot``'s
    stage 1 reads it too).

    Parameters
    ----------
    explore
        How each interval's random action is drawn (:class:`cvq.CollectionSpec`).
    ramp_frames
        Frames over which the start difficulty ramps from 0 to 1 (Learning from Easy Missions);
        0: no schedule, every start's difficulty uniform in [0, 1] (the env's default).
    revisit
        Share of the episodes whose difficulty is uniform in [0, the ramp's value] instead.
    episode_frames
        Frames after which a collection episode is cut (truncated); None: the env's time limit.

    While :func:`cvq.data.collect` runs, the env is wrapped in :class:`EasyMissions`, seeded by
    the collection's seed.
    """

    explore: Explore = "representative"
    ramp_frames: int = 200_000
    revisit: float = 0.5
    episode_frames: Optional[int] = 150

    def __post_init__(self) -> None:
        super().__post_init__()
        frames = self.ramp_frames
        if isinstance(frames, (bool, np.bool_)) or not isinstance(frames, (int, np.integer)) or frames < 0:
            raise ValueError(f"collection: ramp_frames must be an integer >= 0, got {frames!r}")
        object.__setattr__(self, "ramp_frames", int(frames))
        object.__setattr__(self, "revisit", _share("revisit", self.revisit))
        n = self.episode_frames
        if n is not None and (isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or n < 1):
            raise ValueError(f"collection: episode_frames must be an integer >= 1 or None, got {n!r}")

    @contextlib.contextmanager
    def exploring(self, env: Any, seed: Optional[int]) -> Iterator[Any]:
        from cvq.envs.shoot_task import BallShootTask

        if not isinstance(getattr(env.unwrapped, "task", None), BallShootTask):
            raise TypeError(f"collect: a BallShootCollection explores cvq/BallShoot-v0, got "
                            f"{type(env.unwrapped).__name__}")
        start_seed = seed if seed is not None else int(np.random.SeedSequence().generate_state(1)[0])
        yield EasyMissions(env, self.ramp_frames, self.revisit, start_seed, self.episode_frames)
