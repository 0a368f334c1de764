"""The loop of :meth:`cvq.Agent.learn` with its per-frame work in the core.

:class:`cvq._core.OnlineRun` owns what the Python loop (:func:`cvq.rollout.rollout` with its
segmenters, ``Agent._explore`` and ``online.learn``) does per frame: the time to update, the
epsilon-greedy draw on the agent's generator, eq. (9) and the memory's replay. What is left
here is stepping the env: one call into the core per frame, two at an episode's end. It draws
what the Python loop draws and learns what it learns, bit for bit
(``tests/test_core_loop.py``), and serves a plain gymnasium env learned without a callback;
a vector env or a callback (which reads Python state after every frame) takes the Python loop.
"""
from __future__ import annotations

from typing import Any, Dict, Optional

import numpy as np

from cvq import _core
from cvq.rollout import SingleEnvLoop, progress_bar

__all__ = ["serves", "drive"]


def _action_dtype(agent: Any) -> Optional[str]:
    """The Box actions' dtype the core hands out ("float32" or "float64"), or None for another."""
    name = np.dtype(agent._dtype()).name
    return name if name in ("float32", "float64") else None


def serves(agent: Any, loop: Any, callback_active: bool) -> bool:
    """Whether the core's loop can run this :meth:`learn` call: a plain env, no callback, the
    agent's generator a numpy ``PCG64`` and a Box's actions float32 or float64."""
    return (isinstance(loop, SingleEnvLoop) and not callback_active
            and isinstance(agent.np_random.bit_generator, np.random.PCG64)
            and (agent.discrete or _action_dtype(agent) is not None))


def drive(agent: Any, loop: SingleEnvLoop, target: int, schedule: Dict[str, float], bar_on: bool) -> None:
    """Learn from ``agent.num_timesteps`` to ``target`` frames on ``loop``'s env, resetting it as
    the Python loop does (seeded with the agent's seed when the count starts from 0). The
    agent's frame count and generator are brought up to date however the loop ends."""
    run = _core.OnlineRun(agent.learner, target, agent.np_random.bit_generator.state,
                          timing=agent.timing_spec.update_timing(agent.state_grid),
                          memory=agent.online.memory, replays=agent.online.replays,
                          num_timesteps=agent.num_timesteps, action_dtype=_action_dtype(agent) or "float32",
                          action_start=agent._actions.start, **schedule)
    bar = progress_bar(bar_on, target - agent.num_timesteps, "learn", "frame")
    env, options = loop.env, loop.reset_options
    try:
        action = run.start(loop.reset(agent.seed if agent.num_timesteps == 0 else None)[0])
        step, learn, start = env.step, run.step, run.start
        while action is not None:
            obs, reward, terminated, truncated, _ = step(action)
            action = learn(obs, reward, terminated, truncated)
            if terminated or truncated:
                action = start(env.reset(options=options)[0])
            if bar is not None:
                bar.update(1)
    finally:
        agent.num_timesteps = int(run.num_timesteps)
        agent.np_random.bit_generator.state = run.generator
        if bar is not None:
            bar.close()
