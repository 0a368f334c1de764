"""cvq: Continuous Valued Q-learning (Takahashi, Takeda and Asada, 1999).

The learners live in a Rust core (``cvq._core``): ``Grid`` (representative states and
actions, contribution values, eq. 2-4), ``ContinuousQ`` (the paper's method, eq. 5-9),
``TabularQ`` (standard Q-learning, eq. 1), ``UpdateTiming`` (the time to update, sec. 3.3),
``Memory`` (online learning's replay) and ``OnlineRun`` (online learning's per-frame loop).
``TimingSpec`` says when to update (it builds ``UpdateTiming``), ``CollectionSpec`` how
``cvq.data.collect`` explores (an env may recommend one). ``Agent`` drives either
learner on any gymnasium task with Box observations and Box or Discrete actions; ``save`` and ``load``
write and read learners, agents and data sets. Importing cvq registers the gymnasium
environment ``cvq/BallChase-v0``.
"""
from cvq._core import (ArgumentError, ContinuousQ, Grid, Memory, OnlineRun, QLearner, TabularQ, UpdateTiming,
                       __version__)
from cvq.persist import load, save
from cvq.timing import TimingSpec
from cvq.collection import CollectionSpec
from cvq.agent import Agent
from cvq import data, goal
from cvq.envs import register_envs

register_envs()

__all__ = [
    "Agent",
    "ArgumentError",
    "CollectionSpec",
    "ContinuousQ",
    "Grid",
    "Memory",
    "OnlineRun",
    "QLearner",
    "TabularQ",
    "TimingSpec",
    "UpdateTiming",
    "data",
    "goal",
    "load",
    "save",
    "__version__",
]
