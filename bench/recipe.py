"""The README's agent block on cvq/BallChase-v0, seed by seed: does the library's recipe do what
`cvq reproduce`'s enhanced row (annealed replay) does?

    python bench/recipe.py --seeds 0-9                 # the report (docs/reproduction.md)
    python bench/recipe.py --seeds 100-102 --frames 50000
    python bench/recipe.py --seeds 0 --plain           # the old defaults: plain collection, fit only

Per seed, exactly the README's block (analytic camera)::

    env = gym.make("cvq/BallChase-v0", camera="analytic")
    agent = cvq.Agent(env, seed=seed)
    data = collect(env, frames, seed=seed, state_grid=agent.state_grid, action_grid=agent.action_grid)
    agent.fit(data); agent.anneal(data)

then two measures:

* ``episodes``: the mean return of SB3's ``evaluate_policy(agent, env, 20)`` (deterministic; the
  reward is 1 on the goal frame, which ends the episode, so the share of episodes that reach the
  goal from the env's own random starts), here with the env's first reset seeded (``--eval-seed``)
  so that it repeats; SB3 itself is not needed.
* ``starts``: the reproduction's protocol (``cvq.paper.evaluation``: 50 starts 3 m away, bearings
  across the view, 400 frames acting greedily) through the analytic camera, as `cvq reproduce`
  measures its rows: success, final error (px).

Prints one JSON line per seed, then a table with the mean and the worst seed.
"""
from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np


def seeds_of(text: str) -> list:
    out = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out.extend(range(int(lo), int(hi or lo) + 1))
    return out


def episodes(agent, env, n: int, seed: int) -> float:
    """SB3's evaluate_policy(agent, env, n)[0] (deterministic), the first reset seeded."""
    returns = []
    obs, _ = env.reset(seed=seed)
    for _ in range(n):
        total, done = 0.0, False
        while not done:
            action, _ = agent.predict(obs, deterministic=True)
            obs, r, term, trunc, _ = env.step(action)
            total, done = total + float(r), term or trunc
        returns.append(total)
        obs, _ = env.reset()
    return float(np.mean(returns))


def one_seed(seed: int, frames: int, plain: bool, n_episodes: int, eval_seed: int, n_starts: int) -> dict:
    import gymnasium as gym

    import cvq
    from cvq.data import collect
    from cvq.paper.args import Args
    from cvq.paper.evaluation import evaluate_batch, start_list, summarize, widest_bearing

    clock = time.perf_counter()
    env = gym.make("cvq/BallChase-v0", camera="analytic")
    agent = cvq.Agent(env, seed=seed)
    extra = {"collection": cvq.CollectionSpec()} if plain else {"action_grid": agent.action_grid}
    data = collect(env, frames, seed=seed, state_grid=agent.state_grid, **extra)
    collect_s = time.perf_counter() - clock
    agent.fit(data)
    if not plain:
        agent.anneal(data)
    train_s = time.perf_counter() - clock - collect_s
    rate = episodes(agent, env, n_episodes, eval_seed)
    a = Args()
    starts = start_list(seed, n_starts, a.step_distance, a.bearing_fraction * widest_bearing(env, a.step_distance))
    env.close()
    with tempfile.TemporaryDirectory() as tmp:
        path = agent.save(Path(tmp) / "agent.npz")
        m = summarize(evaluate_batch(path, starts, camera="analytic", goal_tolerance=None,
                                     frames=400, workers=1, progress=False))
    return {"seed": seed, "frames": frames, "plain": plain, "episodes": rate, "starts_success": m["success_rate"],
            "starts_final_error_px": m["final_error_px"], "starts_lost": m["ball_lost_rate"],
            "collect_s": round(collect_s, 1), "train_s": round(train_s, 1)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", default="0-9")
    p.add_argument("--frames", type=int, default=100_000)
    p.add_argument("--plain", action="store_true", help="the old defaults: plain collection, fit only")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--eval-seed", type=int, default=12345)
    p.add_argument("--starts", type=int, default=50)
    a = p.parse_args()
    rows = []
    for seed in seeds_of(a.seeds):
        rows.append(one_seed(seed, a.frames, a.plain, a.episodes, a.eval_seed, a.starts))
        print(json.dumps(rows[-1]), flush=True)
    print(f"\n| measure ({len(rows)} seeds, {a.frames} frames{', plain' if a.plain else ''}) | mean | worst (seed) |")
    print("| --- | --- | --- |")
    for key in ("episodes", "starts_success"):
        worst = min(rows, key=lambda r: r[key])
        print(f"| {key} | {np.mean([r[key] for r in rows]):.1%} | {worst[key]:.0%} ({worst['seed']}) |")
    errs = [r for r in rows if r["starts_final_error_px"] is not None]
    if errs:
        worst = max(errs, key=lambda r: r["starts_final_error_px"])
        print(f"| starts_final_error_px | {np.mean([r['starts_final_error_px'] for r in errs]):.1f} | "
              f"{worst['starts_final_error_px']:.1f} ({worst['seed']}) |")


if __name__ == "__main__":
    main()
