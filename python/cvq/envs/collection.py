"""BallChase-v0's recommended collection: :class:`BallChaseCollection` (``env.unwrapped.collection()``).

Random torques from the env's own starts rarely bring the ball to the goal and never hold it
there: the goal's representative state then learns nothing about stopping, and the greedy policy
drives through the goal or stalls short of it. Three choices of where and how exploration goes
make the difference, each a choice of the data only (evaluation is the env's own episode):

* episodes go on through the goal (``terminate_on_goal=False`` while collecting): a goal frame
  pays 1 and the experience bootstraps, as a real robot exploring drives on through the goal;
* the exact representative actions are held (``explore="representative"``), the zero torque
  among them, which uniform torques almost never are;
* a share of the episodes starts at the goal, the robot at rest (:class:`GoalStarts`), and the
  others at 0.35-3 m (the env's default 0.8 m leaves the image's lower rows, the goal's among
  them, nearly unexplored).
"""
from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass
from typing import Any, Iterator, Optional, Tuple

import numpy as np

from cvq.collection import CollectionSpec, Explore
from cvq.envs.camera import DEFAULT_CAMERA
from cvq.envs.goal_starts import GoalStarts
from cvq.envs.task import BallChaseTask

__all__ = ["BallChaseCollection"]


@dataclass(frozen=True)
class BallChaseCollection(CollectionSpec):
    """How to explore ``cvq/BallChase-v0`` for offline replay (the pipeline's stage 1 reads it too).

    Parameters
    ----------
    explore
        How each interval's random action is drawn (:class:`cvq.CollectionSpec`).
    start_distance_range
        The ball's start distance (m) of the episodes that do not start at the goal, as the env's
        argument of that name; the bearing is the env's.
    terminate_on_goal
        Whether the goal ends a collection episode (the env's argument, for the collection only).
    goal_starts
        Share of the episodes that start with the ball near the goal, the robot at rest.

    While :func:`cvq.data.collect` runs, the env's task takes ``start_distance_range`` and
    ``terminate_on_goal`` (restored afterwards) and is wrapped in :class:`GoalStarts`, seeded
    by the collection's seed.
    """

    explore: Explore = "representative"
    start_distance_range: Tuple[float, float] = (0.35, 3.0)
    terminate_on_goal: bool = False
    goal_starts: float = 0.2

    def __post_init__(self) -> None:
        super().__post_init__()
        # the task's own checks of its arguments, with their messages
        task = BallChaseTask(DEFAULT_CAMERA, start_distance_range=self.start_distance_range,
                             terminate_on_goal=self.terminate_on_goal)
        object.__setattr__(self, "start_distance_range", task.start_distance_range)
        share = self.goal_starts
        if isinstance(share, (bool, np.bool_)) or not isinstance(share, (int, float)) \
                or not math.isfinite(share) or not 0.0 <= share <= 1.0:
            raise ValueError(f"collection: goal_starts must be a share in [0, 1], got {share!r}")
        object.__setattr__(self, "goal_starts", float(share))

    @contextlib.contextmanager
    def exploring(self, env: Any, seed: Optional[int]) -> Iterator[Any]:
        task = getattr(env.unwrapped, "task", None)
        if not isinstance(task, BallChaseTask):
            raise TypeError(f"collect: a BallChaseCollection explores cvq/BallChase-v0, got "
                            f"{type(env.unwrapped).__name__}")
        saved = task.start_distance_range, task.terminate_on_goal
        task.start_distance_range, task.terminate_on_goal = self.start_distance_range, self.terminate_on_goal
        try:
            if self.goal_starts > 0:
                start_seed = seed if seed is not None else int(np.random.SeedSequence().generate_state(1)[0])
                yield GoalStarts(env, self.goal_starts, seed=start_seed)
            else:
                yield env
        finally:
            task.start_distance_range, task.terminate_on_goal = saved
