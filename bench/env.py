"""Speed of cvq/BallChase-v0: the rendered step (the ball's window, rendered on the ball's
stage), the full-frame rendered step and the analytic step, measured in one run, and how far
the rendered observation strays from the full frame's.

    python bench/env.py [--steps 600] [--seed 0]

The three envs are stepped in lockstep with the same seeded random actions (the exploration of
the paper's data collection), so that machine load affects all three alike. The windowed and
the full-frame env see the same episodes (the actions do not depend on what they observe; when
either episode ends both reset); the analytic env resets when its own episode ends. The
windowed observation is compared with the full frame's, frame by frame: the share of frames
that differ, and the largest and mean distance of their centroids and difference of their
areas (float32 rounding can put a pixel on the ball's outline on the other side of it in a
window: docs/environment.md). A second pass holds the ball at the goal (0.5 m ahead, the
largest window an episode that reaches the goal renders). The ratios are of mean step times
(throughput), by wall clock and by the thread's CPU time.
A last pass steps the analytic BallChase and the analytic cvq/BallShoot-v0 in lockstep with
the same random actions (each resetting when its own episode ends; BallShoot from its default
starts, difficulty drawn) and prints the ratio of their mean step times (``--shoot-only`` runs
this pass alone).
Targets: rendered / analytic <= 2.5; the analytic step at least 5,000 steps/s through
gymnasium.make (wrappers included); the analytic BallShoot step at most 1.5x BallChase's.
"""
from __future__ import annotations

import argparse
import math
import os
import time

import gymnasium as gym
import numpy as np

import cvq  # noqa: F401  (registers the env)
from cvq.envs import ENV_ID, SHOOT_ENV_ID

MODES = ("window", "full", "analytic")


def make_envs() -> dict[str, gym.Env]:
    envs = {m: gym.make(ENV_ID, camera="analytic" if m == "analytic" else "render")
            for m in MODES}
    envs["full"].unwrapped._windowed = False  # the whole 256 x 220 frame at every step
    return envs


#: the two clocks of a step: wall time, and the CPU time of the thread (pybullet's DIRECT client
#: renders in it), which a loaded machine inflates far less (a niced process waits for its
#: turn between slices, and a longer step waits more often)
CLOCKS = {"wall": time.perf_counter, "cpu": time.thread_time}


def deviation(window: tuple[np.ndarray, dict], full: tuple[np.ndarray, dict]) -> tuple[float, float]:
    """|d centroid| (px; 0 unless the ball is visible in both) and |d area| (px) of a windowed
    observation against the full frame's."""
    (obs_w, info_w), (obs_f, info_f) = window, full
    d_area = abs(info_w["ball_area"] - info_f["ball_area"])
    both = info_w["ball_visible"] and info_f["ball_visible"]
    return (math.dist(obs_w, obs_f) if both else 0.0), d_area


def lockstep(envs: dict[str, gym.Env], actions: np.ndarray, seed: int,
             options: dict | None = None) -> tuple[dict[str, dict[str, list[float]]],
                                                   np.ndarray]:
    """Seconds per step of each env over ``actions`` by each clock (``times[clock][mode]``),
    stepped in turn, and the (|d centroid|, |d area|) of each windowed observation against the
    full frame's, shape (steps, 2)."""
    times: dict[str, dict[str, list[float]]] = {c: {m: [] for m in envs} for c in CLOCKS}
    dev = []
    for env in envs.values():
        env.reset(seed=seed, options=options)
    for a in actions:
        out, ended = {}, {}
        for m, env in envs.items():
            t = {c: clock() for c, clock in CLOCKS.items()}
            obs, _, term, trunc, info = env.step(a)
            for c, clock in CLOCKS.items():
                times[c][m].append(clock() - t[c])
            out[m], ended[m] = (obs, info), term or trunc
        dev.append(deviation(out["window"], out["full"]))
        if ended["window"] or ended["full"]:
            envs["window"].reset(options=options)
            envs["full"].reset(options=options)
        if ended["analytic"]:
            envs["analytic"].reset(options=options)
    return times, np.array(dev)


def report(title: str, times: dict[str, dict[str, list[float]]], dev: np.ndarray) -> None:
    print(f"{title} ({len(dev)} steps each)")
    for m in MODES:
        print(f"  {m:8s} step: wall mean {1e3 * np.mean(times['wall'][m]):7.3f} ms, median "
              f"{1e3 * np.median(times['wall'][m]):7.3f} ms; CPU mean "
              f"{1e3 * np.mean(times['cpu'][m]):7.3f} ms")
    for c in CLOCKS:
        mean = {m: float(np.mean(t)) for m, t in times[c].items()}
        print(f"  {c}: rendered / analytic {mean['window'] / mean['analytic']:.2f}x (target <= "
              f"2.5), rendered / full frame {mean['window'] / mean['full']:.3f}x (full frame / "
              f"analytic {mean['full'] / mean['analytic']:.0f}x)")
    differ = int(np.count_nonzero(dev.any(axis=1)))
    print(f"  observations that differ from the full frame's: {differ} of {len(dev)} "
          f"({differ / len(dev):.2%}); |d centroid| max {dev[:, 0].max():.4f} px, mean "
          f"{dev[:, 0].mean():.2e} px; |d area| max {dev[:, 1].max():.0f} px, mean "
          f"{dev[:, 1].mean():.2e} px")


def shoot_against_chase(steps: int, seed: int) -> None:
    """Mean step times of the analytic BallShoot and BallChase envs in lockstep, and their
    ratio, by both clocks."""
    rng = np.random.default_rng(seed)
    envs = {"chase": gym.make(ENV_ID, camera="analytic"),
            "shoot": gym.make(SHOOT_ENV_ID, camera="analytic")}
    times: dict[str, dict[str, float]] = {c: {m: 0.0 for m in envs} for c in CLOCKS}
    for env in envs.values():
        env.reset(seed=seed)
    for a in rng.uniform(-1, 1, (steps, 2)).astype(np.float32):
        for m, env in envs.items():
            t = {c: clock() for c, clock in CLOCKS.items()}
            _, _, term, trunc, _ = env.step(a)
            for c, clock in CLOCKS.items():
                times[c][m] += clock() - t[c]
            if term or trunc:
                env.reset()
    for env in envs.values():
        env.close()
    print(f"analytic BallShoot against analytic BallChase ({steps} steps each)")
    for c in CLOCKS:
        chase, shoot = (1e6 * times[c][m] / steps for m in ("chase", "shoot"))
        print(f"  {c}: chase {chase:7.1f} us, shoot {shoot:7.1f} us, shoot / chase "
              f"{shoot / chase:.2f}x (target <= 1.5)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--analytic-steps", type=int, default=20000)
    ap.add_argument("--shoot-steps", type=int, default=5000)
    ap.add_argument("--shoot-only", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"load average {load:.2f} on {os.cpu_count()} cores")
    if args.shoot_only:
        shoot_against_chase(args.shoot_steps, args.seed)
        return

    envs = make_envs()
    lockstep(envs, rng.uniform(-1, 1, (20, 2)).astype(np.float32), args.seed)  # warm up
    renderer = envs["window"].unwrapped._renderer
    renderer.tally = type(renderer.tally)()
    times, dev = lockstep(envs, rng.uniform(-1, 1, (args.steps, 2)).astype(np.float32),
                          args.seed)
    report("random actions from the env's random starts", times, dev)
    tally = vars(renderer.tally)
    total = sum(tally.values())
    print("  windowed env's observations: " + ", ".join(
        f"{k.replace('_', ' ')} {v / total:.1%}" for k, v in tally.items()))
    goal = {"ball_distance": 0.5, "ball_bearing": 0.0}
    times, dev = lockstep(envs, np.zeros((max(args.steps // 4, 1), 2), np.float32),
                          args.seed, goal)
    report("ball held at the goal, 0.5 m ahead", times, dev)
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
    shoot_against_chase(args.shoot_steps, args.seed)


if __name__ == "__main__":
    main()
