"""Observation recipes for grids: gymnasium wrappers that give a grid fewer, better axes.

:class:`AnglesFromCosSin` turns each (cos t, sin t) pair of an observation into the angle t,
so that Acrobot-v1's 6 axes become 4 (a 9^4 grid of 6561 vertices instead of 9^6 = 531441,
16 corners a query instead of 64) and Pendulum-v1's 3 become 2.
"""
from __future__ import annotations

from typing import Any, List, Optional, Sequence, Tuple

import gymnasium as gym
import numpy as np

from cvq.errors import argument_error

__all__ = ["AnglesFromCosSin", "cos_sin_pairs"]


def cos_sin_pairs(space: Any) -> List[Tuple[int, int]]:
    """The (cos, sin) pairs of a Box: consecutive axes (0, 1), (2, 3), ... from the first,
    as long as both axes of a pair are bounded by [-1, 1] (Acrobot-v1: axes 0-3; Pendulum-v1:
    axes 0-1)."""
    low, high = np.asarray(space.low).reshape(-1), np.asarray(space.high).reshape(-1)
    pairs: List[Tuple[int, int]] = []
    k = 0
    while k + 1 < low.size and all(low[j] == -1.0 and high[j] == 1.0 for j in (k, k + 1)):
        pairs.append((k, k + 1))
        k += 2
    return pairs


class AnglesFromCosSin(gym.ObservationWrapper):
    """An observation with each (cos t, sin t) pair replaced by t = atan2(sin, cos) in
    [-pi, pi], in the pair's place; the other axes follow unchanged, in their order.

    Args:
        env: an env with a 1-D ``Box`` observation space.
        pairs: the (cos axis, sin axis) pairs; None: :func:`cos_sin_pairs` of the space.

    Example::

        env = cvq.wrappers.AnglesFromCosSin(gym.make("Acrobot-v1"))   # 4-D: t1, t2, dt1, dt2
        agent = cvq.Agent(env, seed=0)

    Raises:
        TypeError: a space that is not a 1-D Box.
        ArgumentError: no pair found, or pairs that name an axis twice or off the space.
    """

    def __init__(self, env: gym.Env, pairs: Optional[Sequence[Tuple[int, int]]] = None) -> None:
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
            raise TypeError(f"env: AnglesFromCosSin needs a 1-D Box observation space, got {space!r}")
        n = space.shape[0]
        found = cos_sin_pairs(space) if pairs is None else [(int(c), int(s)) for c, s in pairs]
        used = [a for p in found for a in p]
        if not found or len(set(used)) != len(used) or not all(0 <= a < n for a in used):
            raise argument_error("pairs", f"need distinct (cos, sin) axes of the {n} observation axes, "
                                          f"got {found!r}")
        self.pairs = found
        first = {c: (c, s) for c, s in found}
        self._keep = [a for a in range(n) if a not in used or a in first]
        low, high = np.asarray(space.low, dtype=np.float64), np.asarray(space.high, dtype=np.float64)
        new_low = [-np.pi if a in first else low[a] for a in self._keep]
        new_high = [np.pi if a in first else high[a] for a in self._keep]
        self._cos = np.array([first[a][0] for a in self._keep if a in first])
        self._sin = np.array([first[a][1] for a in self._keep if a in first])
        self._angle_at = np.array([i for i, a in enumerate(self._keep) if a in first])
        self.observation_space = gym.spaces.Box(np.array(new_low, dtype=space.dtype),
                                                np.array(new_high, dtype=space.dtype), dtype=space.dtype)

    def observation(self, observation: Any) -> np.ndarray:
        obs = np.asarray(observation)
        out = obs[self._keep].astype(self.observation_space.dtype, copy=True)
        out[self._angle_at] = np.arctan2(obs[self._sin], obs[self._cos])
        return out
