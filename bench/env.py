"""Speed of cvq/BallChase-v0: the rendered step (the ball's window, rendered on the ball's
stage), the same windows rendered from the whole scene (cvq 0.3.0's windows), the
full-frame rendered step and the analytic step, measured in one run.

    python bench/env.py [--steps 600] [--seed 0]

The four envs are stepped in lockstep with the same seeded random actions (the exploration of
the paper's data collection), so that machine load affects all four alike; each resets when
its episode ends (all four see the same episodes: the actions do not depend on what they
observe). The observations of the windowed envs are compared with the full frame's, frame by
frame, and the frames that differ are counted (float32 rounding can put a pixel on the ball's
outline on the other side of it in a window: docs/environment.md). A second pass holds the
ball at the goal (0.5 m ahead, the largest window an episode that reaches the goal renders).
The ratios are of mean step times (throughput), by wall clock and by the thread's CPU
time.
Targets: rendered / analytic <= 2.5; the analytic step at least 5,000 steps/s through
gymnasium.make (wrappers included).
"""
from __future__ import annotations

import argparse
import os
import time

import gymnasium as gym
import numpy as np

import cvq  # noqa: F401  (registers the env)
from cvq.envs import ENV_ID

MODES = ("window", "scene window", "full", "analytic")


def make_envs() -> dict[str, gym.Env]:
    envs = {m: gym.make(ENV_ID, camera="analytic" if m == "analytic" else "render")
            for m in MODES}
    envs["scene window"].unwrapped._renderer.ball_alone = False  # windows of the whole scene
    envs["full"].unwrapped._windowed = False  # the whole 256 x 220 frame at every step
    return envs


#: the two clocks of a step: wall time, and the CPU time of the thread (pybullet's DIRECT client
#: renders in it), which a loaded machine inflates far less (a niced process waits for its
#: turn between slices, and a longer step waits more often)
CLOCKS = {"wall": time.perf_counter, "cpu": time.thread_time}


def lockstep(envs: dict[str, gym.Env], actions: np.ndarray, seed: int,
             options: dict | None = None) -> tuple[dict[str, dict[str, list[float]]],
                                                   dict[str, int]]:
    """Seconds per step of each env over ``actions`` by each clock (``times[clock][mode]``),
    stepped in turn, and for each windowed env the number of steps whose observation differs
    from the full frame's."""
    times: dict[str, dict[str, list[float]]] = {c: {m: [] for m in envs} for c in CLOCKS}
    differ = {m: 0 for m in envs if m not in ("full", "analytic")}
    for m, env in envs.items():
        env.reset(seed=seed, options=options)
    for a in actions:
        obs = {}
        for m, env in envs.items():
            t = {c: clock() for c, clock in CLOCKS.items()}
            obs[m], _, term, trunc, _ = env.step(a)
            for c, clock in CLOCKS.items():
                times[c][m].append(clock() - t[c])
            if term or trunc:
                env.reset(options=options)
        for m in differ:
            differ[m] += obs[m].tobytes() != obs["full"].tobytes()
    return times, differ


def report(title: str, times: dict[str, dict[str, list[float]]], differ: dict[str, int]) -> None:
    print(f"{title} ({len(times['wall']['window'])} steps each)")
    for m in MODES:
        print(f"  {m:12s} step: wall mean {1e3 * np.mean(times['wall'][m]):7.3f} ms, median "
              f"{1e3 * np.median(times['wall'][m]):7.3f} ms; CPU mean "
              f"{1e3 * np.mean(times['cpu'][m]):7.3f} ms")
    for c in CLOCKS:
        mean = {m: float(np.mean(t)) for m, t in times[c].items()}
        print(f"  {c}: rendered / analytic {mean['window'] / mean['analytic']:.2f}x (target <= "
              f"2.5; scene window / analytic {mean['scene window'] / mean['analytic']:.2f}x), "
              f"rendered / full frame {mean['window'] / mean['full']:.3f}x (full frame / "
              f"analytic {mean['full'] / mean['analytic']:.0f}x), rendered / scene window "
              f"{mean['window'] / mean['scene window']:.3f}x")
    print("  observations that differ from the full frame's: " + ", ".join(
        f"{m} {n} of {len(times['wall'][m])}" for m, n in differ.items()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--analytic-steps", type=int, default=20000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"load average {load:.2f} on {os.cpu_count()} cores")

    envs = make_envs()
    lockstep(envs, rng.uniform(-1, 1, (20, 2)).astype(np.float32), args.seed)  # warm up
    renderer = envs["window"].unwrapped._renderer
    renderer.counts.clear()
    random_times, differ = lockstep(envs, rng.uniform(-1, 1, (args.steps, 2)).astype(np.float32),
                                    args.seed)
    report("random actions from the env's random starts", random_times, differ)
    counts = dict(renderer.counts)
    total = sum(counts.values())
    print("  windowed frames: " + ", ".join(f"{k} {v / total:.1%}" for k, v in
                                           sorted(counts.items(), key=lambda kv: -kv[1])))
    # "out of sight" and "empty window" render no whole frame: the model proves it empty
    whole = sum(counts.get(k, 0) for k in ("unpredicted", "edge", "outline"))
    print(f"  whole frames rendered (the stage's): {whole} of {total} ({whole / total:.1%})")
    goal = {"ball_distance": 0.5, "ball_bearing": 0.0}
    goal_times, differ = lockstep(envs, np.zeros((max(args.steps // 4, 1), 2), np.float32),
                                  args.seed, goal)
    report("ball held at the goal, 0.5 m ahead", goal_times, differ)
    for env in envs.values():
        env.close()

    env = gym.make(ENV_ID, camera="analytic")
    actions = rng.uniform(-1, 1, (args.analytic_steps, 2)).astype(np.float32)
    env.reset(seed=args.seed)
    t_step = 0.0
    for a in actions:
        t = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        t_step += time.perf_counter() - t
        if term or trunc:
            env.reset()
    env.close()
    rate = len(actions) / t_step
    print(f"analytic step alone: {1e6 / rate:7.1f} us, {rate:,.0f} steps/s (target >= 5,000)")


if __name__ == "__main__":
    main()
