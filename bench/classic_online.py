"""cvq learning online on the classic suite with a recipe (``cvq.recipes``): learning curves.

    PYTHONPATH=python:bench nice -n 19 python bench/classic_online.py --out runs/classic \\
        --seeds 0,1,2                        # the frozen recipe; cells under <out>/runs/
    python bench/classic_online.py --out runs/recipe2_tune --seeds 100,101,102 \\
        --tasks Pendulum-v1 --set interval_extra=4 --tag s2   # tuning: seeds 100 and up only
    python bench/classic_online.py --out runs/classic --report --json docs/classic_online.json

One cell is (task, seed): ``cvq.recipes.agent`` on the task's env (Acrobot-v1 through
``cvq.wrappers.AnglesFromCosSin``; CartPole-v1 with ``classic.cartpole_bounds``), learning
with ``Agent.learn`` in chunks (``reset_num_timesteps=False``) up to each checkpoint of
:data:`CHECKPOINTS`, evaluated there by the bench's evaluation (``_common.eval_episodes``: 20
greedy episodes on the reset seeds 10000-10019). The exploration schedule is the recipe's over
the whole budget: each chunk gets the linear piece of it that falls in the chunk (so the
schedule's end, ``exploration_fraction`` of the budget, must be a checkpoint).

``--set KEY=VALUE`` overrides a field of the family's :class:`cvq.recipes.Recipe` (the grid,
the schedule, ``interval_extra``, ...) or passes an :class:`cvq.Agent` argument.

The record (``<out>/runs/<task>__cvq_recipe2__seed<k>__<frames>.json``) has the fields of
``classic.py``'s records and ``curve``: ``[[frames, mean_return], ...]``, with
``frames_to_threshold`` (the first checkpoint at or above the task's threshold, or None),
``learning_s`` (wall time of the learn calls less the env's), ``learning_cpu_s`` (process CPU
time of the learn calls less the env's) and ``experience_s`` (wall time inside the env).
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence

import gymnasium as gym

import cvq
from cvq import recipes
from cvq.paper.provenance import git_commit
from cvq.wrappers import AnglesFromCosSin

from _common import eval_episodes, load_results, write_bench_json, write_result
from classic import TASKS, Task

CHECKPOINTS = (5_000, 10_000, 25_000, 50_000, 75_000, 100_000)
#: the records' method: the second round of recipes (``cvq_recipe`` was the first round's,
#: frozen in commit 5680948; its records are kept in docs/classic_online.json)
METHOD = "cvq_recipe2"
#: each round's method and label: the reports keep every round's records, labelled
ROUNDS = {"cvq_recipe": "round 1, frozen in 5680948 (tuned on seed 100)",
          METHOD: "round 2, frozen in the commit of the records' source_commit (tuned on seeds 100-102, "
                  "docs/research/recipes.md)"}
#: each task's family and the upper bound of its reward per frame, read from the task's
#: documentation (gymnasium 1.x envs declare no reward_range)
FAMILY = {
    "CartPole-v1": ("balance", 1.0),
    "Pendulum-v1": ("swingup", 0.0),
    "MountainCar-v0": ("goal", -1.0),
    "Acrobot-v1": ("goal", 0.0),
    "MountainCarContinuous-v0": ("goal", 100.0),
    "InvertedPendulum-v5": ("balance", 1.0),
}
#: the task outside the suite, named before any run of it: the recipe unchanged (the balance
#: family: +1 per frame while the pole stands), its unbounded axes bounded by what random
#: actions visit (``cvq.recipes.visited_bounds``, seed 0), solved at gymnasium's
#: reward_threshold 950; needs ``pip install mujoco imageio`` (not in CI)
OUTSIDE: Dict[str, Task] = {
    "InvertedPendulum-v5": Task("InvertedPendulum-v5", "invertedpendulum", 950.0,
                                lambda env: recipes.visited_bounds(env, seed=0)),
}


class CpuTimedEnv(gym.Wrapper):
    """Adds the wall and CPU time of every ``step`` and ``reset`` to its counters."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.wall_s = self.cpu_s = 0.0

    def _timed(self, fn: Callable[[], Any]) -> Any:
        w, c = time.perf_counter(), time.process_time()
        out = fn()
        self.wall_s += time.perf_counter() - w
        self.cpu_s += time.process_time() - c
        return out

    def step(self, action):
        return self._timed(lambda: self.env.step(action))

    def reset(self, **kw):
        return self._timed(lambda: self.env.reset(**kw))


def make_env(task: Task) -> gym.Env:
    """The task's env as the recipe sees it (``cvq.recipes.observation_env``: Acrobot's angles)."""
    return recipes.observation_env(task.make())


def chunk_schedule(schedule: Dict[str, float], start: int, end: int, total: int) -> Dict[str, float]:
    """The piece of the schedule over ``total`` frames that falls in ``[start, end]``, as
    ``Agent.learn``'s arguments for the chunk ending at ``end`` (its own schedule runs over
    ``end`` frames from 0): linear from the schedule's initial value, at the chunk's end the
    value the whole schedule has there. The schedule's end must not fall inside a chunk."""
    e0, e1, f = (schedule[k] for k in ("exploration_initial_eps", "exploration_final_eps", "exploration_fraction"))
    stop = f * total

    def eps(d: float) -> float:
        return e0 + (e1 - e0) * min(1.0, d / stop)

    if start < stop < end:
        raise ValueError(f"the schedule ends at frame {stop:g}, inside the chunk {start}-{end}: make it a checkpoint")
    if start >= stop:
        return {"exploration_initial_eps": e1, "exploration_final_eps": e1, "exploration_fraction": 1.0}
    return {"exploration_initial_eps": e0, "exploration_final_eps": eps(end), "exploration_fraction": 1.0}


def run_cell(task: Task, seed: int, checkpoints: Sequence[int] = CHECKPOINTS,
             overrides: Optional[Dict[str, Any]] = None) -> Dict[str, Any]:
    """Learn ``task`` online on ``seed`` up to each checkpoint; the record with its curve."""
    family, reward_max = FAMILY[task.env_id]
    overrides = dict(overrides or {})
    recipe = recipes.recipe_with(recipes.RECIPES[family], dict(overrides))
    sched = recipe.schedule()
    env = CpuTimedEnv(make_env(task))
    bounds = task.bounds(env) if task.bounds is not None else (None, None)
    agent = recipes.agent(env, family, seed=seed, reward_max=reward_max, observation_low=bounds[0],
                          observation_high=bounds[1], **overrides)
    env.wall_s = env.cpu_s = 0.0  # the interval's measurement is set-up, not learning
    curve: List[List[float]] = []
    wall = cpu = eval_s = 0.0
    done, returns = 0, None
    for stop in checkpoints:
        kw = chunk_schedule(sched, done, stop, checkpoints[-1])
        w, c = time.perf_counter(), time.process_time()
        agent.learn(env, stop - done, reset_num_timesteps=done == 0, **kw)
        wall += time.perf_counter() - w
        cpu += time.process_time() - c
        done = stop
        t0 = time.perf_counter()
        returns = eval_episodes(lambda: make_env(task), agent)
        eval_s += time.perf_counter() - t0
        curve.append([stop, returns["mean_return"]])
    env.close()
    reached = [f for f, r in curve if r >= task.threshold]
    settings = {**recipe.as_dict(), **sched, **overrides, "reward_max": reward_max, "timing": agent.timing,
                "timeout": agent.timeout, "hysteresis": agent.hysteresis, "initial_q": float(agent.q.max()) if
                recipe.optimism != "none" else None, "observation": type(env.env).__name__ if isinstance(env.env, AnglesFromCosSin) else "raw"}
    return {"experience_s": env.wall_s, "learning_s": wall - env.wall_s, "learning_cpu_s": cpu - env.cpu_s,
            "experience_cpu_s": env.cpu_s, "eval_s": eval_s, "frames_learned": done, "metrics": returns,
            "curve": curve, "frames_to_threshold": reached[0] if reached else None,
            "best_return": max(r for _, r in curve), "memory": len(agent.memory) if agent.memory else 0,
            "settings": settings}


def report(out: Path, method: str = METHOD) -> str:
    """The cells of ``method`` under ``<out>/runs/`` as a markdown table: per task the mean
    curve over seeds, each seed's frames to threshold, the seeds that reached it and the
    learning CPU time."""
    import numpy as np

    rows = ["| task (threshold) | seeds | " + " | ".join(f"{c // 1000}k" for c in CHECKPOINTS)
            + " | frames to threshold per seed | reached | learning CPU s |",
            "|---|---|" + "---|" * len(CHECKPOINTS) + "---|---|---|"]
    tasks = {**TASKS, **OUTSIDE}
    for task_id, task in tasks.items():
        recs = [json.loads(p.read_text()) for p in sorted((out / "runs").glob(f"{task.slug}__{method}__seed*.json"))]
        if not recs:
            continue
        curves = np.array([[r for _, r in rec["curve"]] for rec in recs])
        hits = [rec["frames_to_threshold"] for rec in recs]
        cpu = np.array([rec["learning_cpu_s"] for rec in recs])
        cells = [f"{m:.1f} ± {s:.1f}" if len(recs) > 1 else f"{m:.1f}"
                 for m, s in zip(curves.mean(axis=0), curves.std(axis=0))]
        seeds = ",".join(str(rec["seed"]) for rec in recs)
        per_seed = ", ".join("-" if h is None else f"{h // 1000}k" for h in hits)
        rows.append(f"| {task_id} ({task.threshold:g}) | {seeds} | " + " | ".join(cells)
                    + f" | {per_seed} | {sum(h is not None for h in hits)}/{len(recs)} | {cpu.mean():.1f} |")
    return "\n".join(rows)


def against_tiles(out: Path, method: str = METHOD) -> str:
    """``method`` beside tile coding's records (``tiles`` under ``<out>/runs/``) per task:
    seeds at the threshold, frames to it (per seed), and the learning CPU time per 100k
    frames (tile coding's from its 100k runs; ``n/a`` where it has none)."""
    import numpy as np

    rows = ["| task (threshold) | cvq: reached | cvq: frames to threshold per seed | tiles: reached "
            "| tiles: frames to threshold per seed | cvq learning CPU s / 100k | tiles learning CPU s / 100k |",
            "|---|---|---|---|---|---|---|"]

    def per_seed(recs: List[Dict[str, Any]], threshold: float) -> List[Optional[int]]:
        hits = []
        for rec in recs:
            curve = rec.get("curve") or [[rec["frames"], rec["metrics"]["mean_return"]]]
            hits.append(next((f for f, r in curve if r >= threshold), None))
        return hits

    def fmt(hits: List[Optional[int]], seeds: List[int]) -> str:
        return ", ".join(f"{'-' if h is None else f'{h // 1000}k'} (seed {k})" for h, k in zip(hits, seeds)) or "n/a"

    for task in TASKS.values():
        mine = [json.loads(p.read_text()) for p in sorted((out / "runs").glob(f"{task.slug}__{method}__seed*.json"))]
        if not mine:
            continue
        tiles = [json.loads(p.read_text()) for p in sorted((out / "runs").glob(f"{task.slug}__tiles__seed*.json"))]
        full = {r["seed"]: r for r in tiles if r.get("checkpoint_of") is None}  # a run's own record, not a checkpoint
        tiles = sorted(full.values(), key=lambda r: r["seed"])
        h_mine, h_tiles = per_seed(mine, task.threshold), per_seed(tiles, task.threshold)
        cpu_tiles = [r["learning_cpu_s"] for r in tiles if r["frames"] == 100_000 and "learning_cpu_s" in r]
        budgets = ", ".join(f"{r['frames'] // 1000}k" for r in tiles) or "-"
        cpu_t = f"{np.mean(cpu_tiles):.1f}" if cpu_tiles else "n/a"
        cpu_m = np.mean([r["learning_cpu_s"] for r in mine])
        rows.append(f"| {task.env_id} ({task.threshold:g}) | {sum(h is not None for h in h_mine)}/{len(mine)} "
                    f"| {fmt(h_mine, [r['seed'] for r in mine])} "
                    f"| {sum(h is not None for h in h_tiles)}/{len(tiles)} (budget {budgets}) "
                    f"| {fmt(h_tiles, [r['seed'] for r in tiles])} | {cpu_m:.1f} | {cpu_t} |")
    return "\n".join(rows)


def main(argv: Optional[Sequence[str]] = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/classic"))
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--checkpoints", default=",".join(map(str, CHECKPOINTS)))
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a recipe setting (tuning only; a JSON value)")
    ap.add_argument("--tag", default="", help="suffix of the method name in the records (tuning)")
    ap.add_argument("--no-resume", action="store_true")
    ap.add_argument("--report", action="store_true",
                    help="only print the tables of the cells found (every round's, or the --tag's)")
    ap.add_argument("--json", type=Path, default=None, metavar="PATH",
                    help="with --report: also write the cells' records, labelled by round, and their provenance to PATH")
    a = ap.parse_args(argv)
    if a.report:
        methods = [METHOD + f"_{a.tag}"] if a.tag else list(ROUNDS)
        print("\n\n".join(f"{m} ({ROUNDS.get(m, 'tuning')}):\n\n{report(a.out, m)}" for m in methods))
        print(f"\n{methods[-1]} beside tile coding:\n\n{against_tiles(a.out, methods[-1])}")
        if a.json is not None:
            records = [{**r, "round": ROUNDS.get(r["method"], "tuning")}
                       for r in load_results(a.out / "runs") if r.get("method") in methods]
            print(f"wrote {write_bench_json(a.json, 'bench/classic_online.py', records)}")
        return
    overrides = {k: json.loads(v) for k, v in (s.split("=", 1) for s in a.set)}
    checkpoints = [int(c) for c in a.checkpoints.split(",")]
    method = METHOD + (f"_{a.tag}" if a.tag else "")
    for seed in [int(s) for s in a.seeds.split(",")]:
        for task_id in a.tasks.split(","):
            task = {**TASKS, **OUTSIDE}[task_id]
            path = a.out / "runs" / f"{task.slug}__{method}__seed{seed}__{checkpoints[-1]}.json"
            if path.exists() and not a.no_resume:
                continue
            print(f"{_dt.datetime.now():%H:%M:%S} {task_id} {method} seed {seed} ...", end=" ", flush=True)
            t0 = time.perf_counter()
            rec = {"task": task_id, "method": method, "seed": seed, "frames": checkpoints[-1],
                   "source": f"cvq.recipes {FAMILY[task_id][0]!r}, online Agent.learn with memory",
                   "cvq_version": cvq.__version__, "loadavg_start": list(os.getloadavg()),
                   "source_commit": git_commit()}
            rec.update(run_cell(task, seed, checkpoints, overrides))
            rec["cell_s"] = time.perf_counter() - t0
            write_result(path, rec)
            print(" ".join(f"{f // 1000}k:{r:.0f}" for f, r in rec["curve"]),
                  f"| {rec['learning_cpu_s']:.1f} cpu s, {rec['cell_s']:.0f} s", flush=True)


if __name__ == "__main__":
    main()
