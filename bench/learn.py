"""Frames per second of ``Agent.learn`` on CartPole-v1, excluding the env, with and without memory.

    PYTHONPATH=python:bench python bench/learn.py [--frames 20000] [--replays 10] [--rounds 3]

Both agents are the ``"balance"`` recipe's (``cvq.recipes.agent``: its grid, gamma, the update
interval of its rule, its exploration schedule) on CartPole-v1 with the bounds of
``classic.cartpole_bounds``, one with its memory (``memory_size``, ``--replays`` per update),
one without (``memory_size=0``). Each round learns ``--frames`` frames with each, alternated; the time of a
round is the process CPU time of the ``learn`` call less the CPU time inside the env's
``step``/``reset`` (``classic_online.CpuTimedEnv``). Prints frames/s of the best round of
each and their ratio (with memory / without), measured in the same run.
"""
from __future__ import annotations

import argparse
import time
from typing import Optional, Sequence

import gymnasium as gym

from cvq import recipes

from classic import cartpole_bounds
from classic_online import CpuTimedEnv


def frames_per_s(memory: bool, frames: int, replays: int, seed: int) -> float:
    env = CpuTimedEnv(gym.make("CartPole-v1"))
    low, high = cartpole_bounds(env)
    r = recipes.RECIPES["balance"]
    agent = recipes.agent(env, "balance", seed=seed, observation_low=low, observation_high=high,
                          memory_size=r.memory_size if memory else 0, replays=replays if memory else 0)
    env.cpu_s = 0.0  # the interval rule's measurement is set-up
    c = time.process_time()
    agent.learn(env, frames, **r.schedule())
    cpu = time.process_time() - c - env.cpu_s
    env.close()
    return frames / cpu


def main(argv: Optional[Sequence[str]] = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=20_000)
    ap.add_argument("--replays", type=int, default=recipes.RECIPES["balance"].replays)
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args(argv)
    best = {True: 0.0, False: 0.0}
    for k in range(a.rounds):
        for memory in (False, True):
            best[memory] = max(best[memory], frames_per_s(memory, a.frames, a.replays, seed=k))
    print(f"Agent.learn on CartPole-v1, the balance recipe, {a.frames} frames, best of {a.rounds} rounds, "
          f"excluding the env (process CPU time)")
    print(f"  without memory:            {best[False]:9.0f} frames/s")
    print(f"  with memory ({a.replays} replays/update): {best[True]:9.0f} frames/s")
    print(f"  ratio with / without:      {best[True] / best[False]:9.2f}")


if __name__ == "__main__":
    main()
