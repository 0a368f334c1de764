"""Collection episodes that start at the goal, the robot at rest.

BallChase's random start keeps the ball's centroid more than twice the goal tolerance away
from the goal, and random torques reach the goal only while moving, so an exploring robot
almost never experiences what holding still at the goal does: the goal's row of Q is learned
from passages through it. :class:`GoalStarts` makes a share of the collection episodes start
with the ball near the goal instead (distance and bearing uniform in small ranges around the
goal's 0.5 m straight ahead), the robot at rest; the exploration then goes on as usual. It is a
choice of where exploration starts (:class:`cvq.envs.collection.BallChaseCollection`); evaluation
is unchanged.
"""
from __future__ import annotations

from typing import Any, Dict, Optional, Tuple

import gymnasium
import numpy as np

__all__ = ["GoalStarts", "GOAL_DISTANCE", "DISTANCE_RANGE", "BEARING_RANGE"]

GOAL_DISTANCE = 0.5
"""the ball's distance (m, straight ahead) whose centroid is the goal (128, 110)"""
DISTANCE_RANGE: Tuple[float, float] = (0.4, 0.6)
"""a goal start's ball distance (m): about 1.5 goal tolerances either side of the goal in y"""
BEARING_RANGE: Tuple[float, float] = (-5.0, 5.0)
"""a goal start's ball bearing (degrees): about 1.5 goal tolerances either side in x"""


class GoalStarts(gymnasium.Wrapper):
    """Start a share ``share`` of the episodes near the goal (:data:`DISTANCE_RANGE`,
    :data:`BEARING_RANGE`), the others as the wrapped env would. Seeded by ``seed`` (its own
    generator, apart from the env's and the exploration's)."""

    def __init__(self, env: gymnasium.Env, share: float, seed: int):
        super().__init__(env)
        if not 0.0 <= float(share) <= 1.0:
            raise ValueError(f"share: expected a fraction in [0, 1], got {share!r}")
        self.share = float(share)
        self._rng = np.random.default_rng((int(seed), 15))

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None):
        if options is None and self._rng.random() < self.share:
            options = {"ball_distance": float(self._rng.uniform(*DISTANCE_RANGE)),
                       "ball_bearing": float(self._rng.uniform(*BEARING_RANGE))}
        return self.env.reset(seed=seed, options=options)
