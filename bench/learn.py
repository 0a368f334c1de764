"""Frames per second of ``Agent.learn`` on CartPole-v1, excluding the env, with and without memory,
in the core's loop and in the Python loop.

    PYTHONPATH=python:bench python bench/learn.py [--frames 20000] [--replays 10] [--rounds 3]

Every agent is the ``"balance"`` recipe's (``cvq.recipes.agent``: its grid, gamma, the update
interval of its rule, its exploration schedule) on CartPole-v1 with the bounds of
``classic.cartpole_bounds``, with its memory (``memory_size``, ``--replays`` per update) or
without (``memory_size=0``), learning in the core's per-frame loop (``learn``'s default,
:class:`cvq.OnlineRun`) or in the Python loop it replaced (``learn(..., fast=False)``), which
is the baseline, measured in the same run. Each round learns ``--frames`` frames with each of
the four, alternated; the time of a round is the process CPU time of the ``learn`` call less
the CPU time inside the env's ``step``/``reset`` (``classic_online.CpuTimedEnv``). Prints
frames/s of the best round of each, the ratio core / Python per row and the ratio with /
without memory per column. Both loops learn the same table (tests/test_core_loop.py).
"""
from __future__ import annotations

import argparse
import time
from typing import Dict, Optional, Sequence, Tuple

import gymnasium as gym

from cvq import recipes

from classic import cartpole_bounds
from classic_online import CpuTimedEnv

#: the target of issue 25 for learning with memory, frames/s excluding the env
TARGET = 20_000


def frames_per_s(memory: bool, fast: bool, frames: int, replays: int, seed: int) -> float:
    env = CpuTimedEnv(gym.make("CartPole-v1"))
    low, high = cartpole_bounds(env)
    r = recipes.RECIPES["balance"]
    agent = recipes.agent(env, "balance", seed=seed, observation_low=low, observation_high=high,
                          memory_size=r.memory_size if memory else 0, replays=replays if memory else 0)
    env.cpu_s = 0.0  # the interval rule's measurement is set-up
    c = time.process_time()
    agent.learn(env, frames, fast=fast, **r.schedule())
    cpu = time.process_time() - c - env.cpu_s
    env.close()
    return frames / cpu


def main(argv: Optional[Sequence[str]] = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=20_000)
    ap.add_argument("--replays", type=int, default=recipes.RECIPES["balance"].replays)
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args(argv)
    cells = [(memory, fast) for memory in (False, True) for fast in (False, True)]
    best: Dict[Tuple[bool, bool], float] = {c: 0.0 for c in cells}
    for k in range(a.rounds):
        for memory, fast in cells:
            best[memory, fast] = max(best[memory, fast], frames_per_s(memory, fast, a.frames, a.replays, seed=k))
    print(f"Agent.learn on CartPole-v1, the balance recipe, {a.frames} frames, best of {a.rounds} rounds, "
          f"excluding the env (process CPU time), frames/s")
    print(f"  {'':34s} {'Python loop':>12s} {'core loop':>12s} {'core/Python':>12s}")
    for memory, label in ((False, "without memory"), (True, f"with memory ({a.replays} replays/update)")):
        py, core = best[memory, False], best[memory, True]
        print(f"  {label:34s} {py:12.0f} {core:12.0f} {core / py:12.2f}")
    ratio = [best[True, fast] / best[False, fast] for fast in (False, True)]
    print(f"  {'ratio with / without memory':34s} {ratio[0]:12.2f} {ratio[1]:12.2f}")
    verdict = "met" if best[True, True] >= TARGET else "missed"
    print(f"  target with memory, core loop: {TARGET} frames/s: {verdict}")


if __name__ == "__main__":
    main()
