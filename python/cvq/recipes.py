"""Recipes: how to set up :class:`cvq.Agent` for online learning on a task family, in a few lines.

A recipe fixes what a user would otherwise tune (grid, gamma, memory, exploration) and
derives the rest from the task by rules that need no tuning:

* the **update interval** (:func:`interval_for`): the time to update's ``timeout`` is the
  median number of frames the dominant representative state of the grid stays the same under
  random actions (the task's time scale measured in the grid's cells), plus the family's
  ``interval_extra`` frames and at least its ``interval_min``: a stay longer than the typical
  one is "the situation doesn't change for a specific period" of section 3.3 (``"goal"``: the
  median stay, at least 3 frames; ``"balance"`` and ``"swingup"``: the median stay + 2);
* **optimism** (the family's ``optimism``): ``"goal"`` starts the table at the reward's bound
  per frame (given, or the env's finite ``reward_range``), which bounds every return where the
  goal ends the episode and every other frame costs; ``"sum"`` at
  :func:`cvq.online.optimistic_q`, the bound of a discounted sum of such rewards; ``"none"``
  at 0;
* **observations** (:func:`observation_env`): (cos, sin) pairs become angles
  (:class:`cvq.wrappers.AnglesFromCosSin`) when the raw grid would pass :data:`MAX_VERTICES`
  (Acrobot-v1: 9^6; Pendulum-v1's 9^3 keeps its pairs, which resolve the top better than 9
  angles do), and unbounded axes take bounds from the task's physics (docs/classic.md) or,
  without, from what random actions visit (:func:`visited_bounds`).

Example::

    env = cvq.recipes.observation_env(gym.make("Acrobot-v1"))    # its angles: 4 axes, not 6
    agent = cvq.recipes.agent(env, "goal", reward_max=0.0, seed=0)
    agent.learn(env, 100_000, **cvq.recipes.RECIPES["goal"].schedule())

The families and their settings are documented in docs/agent.md ("Recipes"); they were chosen
on seeds 100-102 (docs/research/recipes.md) and frozen before seeds 0-2 ran (docs/classic.md).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from typing import Any, Dict, Optional

import numpy as np

from cvq.agent import Agent
from cvq.errors import argument_error, count
from cvq.online import optimistic_q, reward_bound
from cvq.space_grids import observation_grid, spaces_of
from cvq.wrappers import AnglesFromCosSin, cos_sin_pairs

__all__ = ["Recipe", "RECIPES", "OPTIMISM", "agent", "recipe_with", "interval_for", "dwell_frames", "visited_bounds", "observation_env",
           "MAX_VERTICES"]


@dataclass(frozen=True)
class Recipe:
    """The settings of one task family (see :data:`RECIPES`)."""

    family: str
    state_num: int
    action_num: int
    alpha: float
    gamma: float
    memory_size: int
    replays: int
    optimism: str
    exploration_initial_eps: float
    exploration_final_eps: float
    exploration_fraction: float
    interval_extra: int = 2
    interval_min: int = 1

    def schedule(self) -> Dict[str, float]:
        """The keyword arguments of :meth:`cvq.Agent.learn`'s exploration schedule."""
        return {"exploration_initial_eps": self.exploration_initial_eps,
                "exploration_final_eps": self.exploration_final_eps,
                "exploration_fraction": self.exploration_fraction}

    def as_dict(self) -> Dict[str, Any]:
        return asdict(self)


#: ``"goal"``: reach a goal that ends the episode, paying a cost per frame until then (sparse:
#: random actions rarely get there; MountainCar, Acrobot, MountainCarContinuous).
#: ``"balance"``: keep the system near an unstable point, rewarded per frame for staying, the
#: episode ending when it falls (random actions fall within a few frames; CartPole,
#: InvertedPendulum).
#: ``"swingup"``: drive the system to an unstable point and hold it there, a cost per frame
#: from the state, no terminal state (random actions visit every state in every episode, so
#: exploring at random throughout and replaying suffices; Pendulum).
RECIPES: Dict[str, Recipe] = {
    "goal": Recipe("goal", state_num=9, action_num=5, alpha=0.2, gamma=0.99, memory_size=100_000,
                   replays=10, optimism="goal", exploration_initial_eps=0.1,
                   exploration_final_eps=0.0, exploration_fraction=0.5, interval_extra=0, interval_min=3),
    "balance": Recipe("balance", state_num=9, action_num=5, alpha=0.2, gamma=0.99, memory_size=100_000,
                      replays=10, optimism="none", exploration_initial_eps=1.0,
                      exploration_final_eps=0.0, exploration_fraction=0.5),
    "swingup": Recipe("swingup", state_num=9, action_num=5, alpha=0.2, gamma=0.9, memory_size=100_000,
                      replays=50, optimism="none", exploration_initial_eps=1.0,
                      exploration_final_eps=1.0, exploration_fraction=1.0),
}
#: the values of :attr:`Recipe.optimism`
OPTIMISM = ("none", "goal", "sum")


#: the most vertices a grid of the raw observation may have before (cos, sin) pairs become angles
MAX_VERTICES = 10_000


def observation_env(env: Any, state_num: int = 9) -> Any:
    """``env`` with its (cos, sin) pairs as angles (:class:`cvq.wrappers.AnglesFromCosSin`) when
    a grid of ``state_num`` points per raw axis would have more than :data:`MAX_VERTICES`
    vertices and the space has such pairs; else ``env`` itself."""
    space = env.observation_space
    if cos_sin_pairs(space) and state_num ** int(np.prod(space.shape)) > MAX_VERTICES:
        return AnglesFromCosSin(env)
    return env


def dwell_frames(env: Any, state_grid: Any, frames: int = 5000, seed: int = 0) -> float:
    """The median number of frames the dominant representative state (:meth:`cvq.Grid.nearest`)
    stays the same while ``env`` is driven by uniformly random actions (seeded), over
    ``frames`` frames; a stay cut by an episode's end counts as it stands."""
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    stays, current, length = [], state_grid.nearest(np.asarray(obs, dtype=np.float64)), 0
    for _ in range(frames):
        obs, _, term, trunc, _ = env.step(env.action_space.sample())
        v = state_grid.nearest(np.asarray(obs, dtype=np.float64))
        length += 1
        if v != current or term or trunc:
            stays.append(length)
            length = 0
        current = v
        if term or trunc:
            obs, _ = env.reset()
            current = state_grid.nearest(np.asarray(obs, dtype=np.float64))
    if length:
        stays.append(length)
    return float(np.median(stays))


def visited_bounds(env: Any, frames: int = 5000, seed: int = 0):
    """Grid bounds for a Box with unbounded axes, when the task's physics gives none: each
    finite bound as it is, each infinite one the least / greatest value the axis takes while
    ``env`` is driven by uniformly random actions (seeded) for ``frames`` frames. Returns
    ``(low, high)`` float64 arrays. (CartPole-v1's bounds come from its physics instead:
    docs/classic.md.)"""
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    seen = [np.asarray(obs, dtype=np.float64)]
    for _ in range(frames):
        obs, _, term, trunc, _ = env.step(env.action_space.sample())
        seen.append(np.asarray(obs, dtype=np.float64))
        if term or trunc:
            obs, _ = env.reset()
            seen.append(np.asarray(obs, dtype=np.float64))
    visited = np.array(seen)
    low = np.asarray(env.observation_space.low, dtype=np.float64).reshape(-1).copy()
    high = np.asarray(env.observation_space.high, dtype=np.float64).reshape(-1).copy()
    low[~np.isfinite(low)] = visited.min(axis=0)[~np.isfinite(low)]
    high[~np.isfinite(high)] = visited.max(axis=0)[~np.isfinite(high)]
    return low, high


def interval_for(env: Any, state_grid: Any, frames: int = 5000, seed: int = 0, extra: int = 2,
                 minimum: int = 1) -> Dict[str, Any]:
    """The time to update from the task's time scale: ``{"timing": True, "timeout":
    max(median stay + extra, minimum)}`` (:func:`dwell_frames`, rounded; hysteresis stays the
    default)."""
    extra, minimum = count(extra, "extra", minimum=0), count(minimum, "minimum", minimum=1)
    return {"timing": True, "timeout": max(int(round(dwell_frames(env, state_grid, frames, seed))) + extra, minimum)}


def agent(env: Any, family: str, *, seed: Optional[int] = None, reward_max: Optional[float] = None,
          observation_low: Any = None, observation_high: Any = None, **overrides: Any) -> Agent:
    """A :class:`cvq.Agent` on ``env`` with the recipe of ``family`` (a key of :data:`RECIPES`):
    its grid, alpha, gamma and memory, the update interval of :func:`interval_for` (measured on
    ``env`` with ``seed``), and ``initial_q`` from the family's ``optimism`` and ``reward_max``
    (or the env's finite ``reward_range``). An override named like a :class:`Recipe` field
    replaces the family's value before anything is derived from it (``state_num=15`` measures
    the interval on the 15-point grid); the schedule's fields are :meth:`Recipe.schedule`'s, so
    they do not reach :class:`cvq.Agent`. Every other override goes to :class:`cvq.Agent`
    unchanged.

    Raises:
        ArgumentError: an unknown ``family`` or ``optimism``, or an optimistic family without a
            reward bound.
    """
    if family not in RECIPES:
        raise argument_error("family", f"must be one of {sorted(RECIPES)}, got {family!r}")
    r = recipe_with(RECIPES[family], overrides)
    obs_space, act_space = spaces_of(env, None)
    probe = observation_grid(obs_space, observation_low, observation_high, r.state_num, "multilinear")
    kw: Dict[str, Any] = dict(state_num=r.state_num, alpha=r.alpha, gamma=r.gamma, seed=seed,
                              memory_size=r.memory_size, replays=r.replays,
                              observation_low=observation_low, observation_high=observation_high)
    kw.update(interval_for(env, probe, seed=0 if seed is None else seed, extra=r.interval_extra,
                           minimum=r.interval_min))
    if hasattr(act_space, "high"):
        kw["action_num"] = r.action_num
    if r.optimism != "none":
        bound = reward_max if reward_max is not None else reward_bound(env)
        if bound is None:
            raise argument_error("reward_max", f"the {family!r} recipe starts optimistic: give the reward's "
                                               "upper bound per frame (the env declares no finite reward_range)")
        # "goal": the goal ends the episode and every other frame costs, so its reward bounds every return
        kw["initial_q"] = float(bound) if r.optimism == "goal" else optimistic_q(bound, r.gamma, kw.get("timeout", 1))
    kw.update(overrides)
    return Agent(obs_space, act_space, **kw)


def recipe_with(recipe: Recipe, overrides: Dict[str, Any]) -> Recipe:
    """``recipe`` with the overrides named like its fields (taken out of ``overrides``, which
    keeps the rest for :class:`cvq.Agent`).

    Raises:
        ArgumentError: an ``optimism`` not in :data:`OPTIMISM`.
    """
    names = {f.name for f in fields(Recipe)} - {"family"}
    r = replace(recipe, **{k: overrides.pop(k) for k in list(overrides) if k in names})
    if r.optimism not in OPTIMISM:
        raise argument_error("optimism", f"must be one of {list(OPTIMISM)}, got {r.optimism!r}")
    return r
