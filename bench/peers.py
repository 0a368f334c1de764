"""cvq beside what users pick today: Stable-Baselines3 SAC and PPO on the same tasks.

    pip install -e '.[peers]'        # stable-baselines3, which pulls torch (a few GB)
    nohup nice -n 19 python bench/peers.py --out runs/peers > runs/peers.log 2>&1 &
    python bench/peers.py --out runs/peers --report --figure docs/peers.png   # table + figure

Every method is trained on the same task with the same frame budgets and every policy is
evaluated by the same code, through SB3's ``predict(obs, deterministic=True)`` (cvq's
``Agent.predict`` is the greedy policy of eq. 6-7):

* **SB3 SAC and PPO** with their documented defaults (``SAC("MlpPolicy", env)``,
  ``PPO("MlpPolicy", env)``), and on Pendulum-v1 also with the rl-zoo's tuned
  hyperparameters (``sac_zoo``, ``ppo_zoo``; from DLR-RM/rl-baselines3-zoo,
  ``hyperparams/sac.yml`` at commit c94924e5 and ``hyperparams/ppo.yml`` at commit 208b6fdf).
* **cvq** (``ContinuousQ``) and **tabular** (``TabularQ``) through ``cvq.Agent``: random
  exploration of the budget's frames (``cvq.data.collect``, actions held until the paper's
  update times), then offline replay (``Agent.fit``). Settings chosen a priori, not tuned
  here: the paper's (9 representative states and 5 representative actions per axis, alpha
  0.2, gamma 0.9, timeout 30, hysteresis 0.01) on every task, and on BallChase the
  reproduction's collection env (ball 0.35-3 m away). A third cvq method joins through
  :data:`METHODS`: ``cvq_refined``, the same data fitted by ``Agent.refine`` (a refined state grid).
* **tile coding** (``tiles``, BallChase only): the classic suite's tile coder, online, in the
  env the pipeline's collection explores, evaluated by the pipeline's batch through both
  cameras (``peers_tiles.py``; ``--plan tiles`` runs it alone).

Tasks and metrics (evaluations fixed before any result was seen):

* ``cvq/BallChase-v0`` (``camera="analytic"``): the reproduction's 50-start protocol
  (``cvq.paper.experiment``: ``batch_starts`` of the run's seed, ``run_policy``, ``run_stats``,
  ``summarize``): success, final error, jerk, ball lost. All methods train on the
  reproduction's collection env (ball 0.35-3 m away, the episode ends at the goal).
* ``Pendulum-v1``: mean return over 20 episodes seeded 10000-10019.
* ``MountainCarContinuous-v0``: success rate (goal reached before the 999-step limit) and
  mean return over 20 episodes seeded 10000-10019.

Budgets are 25k, 100k and 400k frames. One run per (task, method, seed) is evaluated at each
checkpoint: for SAC and PPO this is the same as separate runs of each budget, since their
defaults (and the zoo's Pendulum settings) have no schedule over the total budget (constant
learning rate, clip range and entropy settings; SAC's 1M replay buffer never fills). PPO updates
once per rollout (2048 frames; the zoo's 4 x 1024): at a checkpoint its policy has learned
from the completed rollouts only (``frames_learned`` in the JSON). cvq's data sets of one seed
are nested: each budget is collected by ``collect`` with the same seed, so the 25k set is
the prefix of the 100k set, which is the prefix of the 400k set (checked, ``nested`` in
the JSON); each budget is then fitted from scratch.

Wall time: ``experience_s`` is the time spent inside the env's ``step``/``reset`` (one timing
wrapper for every method), ``learning_s`` everything else of training (for SB3 the rollout's
forward passes and the gradient steps; for cvq the collection loop's bookkeeping and the
offline replay); evaluation time is excluded from both.

Cost and the cuts, decided up front from per-frame costs measured here (2 shared cores,
``nice -n 19``, torch on one thread): on a lightly loaded machine (load ~2) SAC took ~11
ms/frame (a 400k run ~75 min, 100k ~18 min), PPO ~0.6 ms/frame, the envs 0.02-0.12 ms/frame;
under the load the bench met (5-7 on 2 cores) SAC took ~29 ms/frame (25k: 12 min) and
BallChase's collection ~0.5 ms/frame. A session had ~2 h of one niced core, so the default
plan (``--plan default``, tiers run in this order, most informative first) is:

* cvq and tabular (one data set per task, seed and budget): 25k/100k/400k, seeds 0-2, every
  task (~30 min under that load);
* SAC on BallChase, seed 0, 25k; then PPO (defaults; the zoo's on Pendulum), 25k/100k,
  seeds 0-2 (~40 min): PPO is cut at 100k;
* SAC (defaults; the zoo's on Pendulum), 25k: one seed on every task first, then seeds 1-2
  (~12 min a run): SAC is cut at 25k;
* last, SAC on BallChase seed 0 to 100k (retrained from the start, ~50 min).

``--plan full`` runs every method to 400k (about 14 h for SAC alone on an idle core).
Each checkpoint's JSON is written (atomically) the moment it is evaluated, so an interrupted
bench keeps what it finished, and a rerun of the same command skips what exists (``--no-resume``
redoes it). The whole default plan takes ~4 h under that load (~2 h on an idle core). ``--report`` rebuilds ``peers.md`` (table) and ``peers.png`` (the figure)
from the JSON files alone.
"""
from __future__ import annotations

import os

# One BLAS thread, set before numpy loads (as bench/classic.py): the tile coder's dense dot
# products otherwise spin OpenBLAS threads on the shared cores.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import datetime as _dt  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import gymnasium as gym
import numpy as np

from cvq.agent import Agent
from cvq.data import CollectionSpec, collect
from cvq.paper.experiment import Args, batch_starts, fps_of, run_policy, run_stats, summarize, widest_bearing

from _common import (Clock, TimedEnv, cell, eval_episodes, load_results, sb3_checkpoints,  # noqa: E402
                     write_bench_json, write_result)
from peers_shoot import BALLSHOOT, SHOOT_COLUMNS, SHOOT_FRAMES, ballshoot_train_env, eval_ballshoot  # noqa: E402

BALLCHASE = "cvq/BallChase-v0"
PENDULUM = "Pendulum-v1"
MOUNTAINCAR = "MountainCarContinuous-v0"
TASKS_ORDER = (BALLCHASE, PENDULUM, MOUNTAINCAR, BALLSHOOT)
#: ``--task shoot``: BallShoot-v0 alone (bench/peers_shoot.py)
TASK_NAMES = {"shoot": BALLSHOOT}
CHECKPOINTS = (25_000, 100_000, 400_000)
SEEDS = (0, 1, 2)


# ----------------------------------------------------------------------------------------
# tasks: the training env and one evaluation for every policy
# ----------------------------------------------------------------------------------------
class _Actor:
    """``act(obs)`` for ``cvq.paper.experiment.run_policy`` from any SB3-style ``predict``."""

    def __init__(self, predictor) -> None:
        self.predictor = predictor

    def act(self, obs):
        return self.predictor.predict(obs, deterministic=True)[0]


def _ballchase_train_env() -> gym.Env:
    a = Args()
    return gym.make(BALLCHASE, camera="analytic", start_distance_range=tuple(a.collect_distance),
                    terminate_on_goal=(a.collect_goal == "terminal"))


_STARTS: Dict[int, Tuple[list, int, float]] = {}


def _ballchase_starts(env, seed: int) -> Tuple[list, int, float]:
    if seed not in _STARTS:
        args = Args(seed=seed, batch_camera="analytic")
        max_bearing = widest_bearing(env, args.step_distance)
        _STARTS[seed] = (batch_starts(args, max_bearing), int(env.spec.max_episode_steps),
                         float(env.unwrapped.goal_tolerance))
    return _STARTS[seed]


def eval_ballchase(predictor, seed: int) -> Dict[str, Any]:
    """The reproduction's 50-start step-response protocol (analytic camera)."""
    env = gym.make(BALLCHASE, camera="analytic")
    try:
        starts, frames, tol = _ballchase_starts(env, seed)
        actor: Any = _Actor(predictor)  # run_policy calls only .act(obs); its annotation says Agent
        stats = [run_stats(run_policy(env, actor, seed=s["seed"], distance=s["ball_distance"],
                                      bearing=s["ball_bearing"], frames=frames, goal_tolerance=tol), fps_of(env))
                 for s in starts]
    finally:
        env.close()
    m = summarize(stats)
    return {k: m[k] for k in ("starts", "success_rate", "final_error_px", "final_error_runs", "jerk",
                              "ball_lost_rate", "time_to_goal_s")}


@dataclass(frozen=True)
class Task:
    env_id: str
    slug: str
    make_train_env: Callable[[], gym.Env]
    evaluate: Callable[[Any, int], Dict[str, Any]]
    plotted: Tuple[str, ...]
    """metrics plotted in the figure, one row each"""
    columns: Tuple[Tuple[str, str], ...]
    """(metric, format) columns of the table"""


TASKS: Dict[str, Task] = {
    BALLCHASE: Task(BALLCHASE, "ballchase", _ballchase_train_env, eval_ballchase,
                    ("success_rate", "final_error_px", "ball_lost_rate"),
                    (("success_rate", "{:.0%}"), ("final_error_px", "{:.1f}"), ("jerk", "{:.4f}"),
                     ("ball_lost_rate", "{:.0%}"))),
    PENDULUM: Task(PENDULUM, "pendulum", lambda: gym.make(PENDULUM),
                   lambda p, seed: eval_episodes(PENDULUM, p), ("mean_return",),
                   (("mean_return", "{:.0f}"),)),
    MOUNTAINCAR: Task(MOUNTAINCAR, "mountaincar", lambda: gym.make(MOUNTAINCAR),
                      lambda p, seed: eval_episodes(MOUNTAINCAR, p), ("success_rate",),
                      (("success_rate", "{:.0%}"), ("mean_return", "{:.1f}"))),
    BALLSHOOT: Task(BALLSHOOT, "ballshoot", ballshoot_train_env,
                    lambda p, seed: eval_ballshoot(_Actor(p), seed), ("success_rate", "success_hard_rate"),
                    SHOOT_COLUMNS),
}


# ----------------------------------------------------------------------------------------
# methods
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Sb3Method:
    """An SB3 algorithm with fixed hyperparameters (SB3's defaults unless given)."""

    algo: str
    kwargs: Dict[str, Any] = field(default_factory=dict)
    n_envs: int = 1
    tasks: Optional[Tuple[str, ...]] = None
    source: str = "SB3 2.9 defaults"
    family: str = "sb3"


@dataclass(frozen=True)
class CvqMethod:
    """A cvq.Agent method: random exploration of the budget, then offline replay (+ ``train``)."""

    method: str
    train: Optional[Callable[[Agent, Any], Dict[str, Any]]] = None
    """after ``Agent.fit``: extra training on the same data set (e.g. refinement), or None"""
    tasks: Optional[Tuple[str, ...]] = None
    source: str = "the paper's settings (a priori)"
    family: str = "cvq"
    #: the shoot task's cvq learners are the pipeline's (cvq reproduce --task shoot)
    skip_tasks: Tuple[str, ...] = (BALLSHOOT,)


@dataclass(frozen=True)
class TilesMethod:
    """The classic suite's tile coder, online (``peers_tiles.py``)."""

    tasks: Optional[Tuple[str, ...]] = (BALLCHASE,)
    source: str = ("mushroom-rl TrueOnlineSARSALambda on Tiles, online, the classic suite's settings "
                   "(classic_peers.TILES)")
    family: str = "tiles"


_ZOO = "rl-baselines3-zoo hyperparams/{}.yml (DLR-RM, commit {}), Pendulum-v1"
METHODS: Dict[str, Any] = {
    "cvq": CvqMethod("cvq"),
    "tabular": CvqMethod("tabular"),
    "ppo": Sb3Method("PPO"),
    "ppo_zoo": Sb3Method("PPO", dict(n_steps=1024, gae_lambda=0.95, gamma=0.9, n_epochs=10, ent_coef=0.0,
                                     learning_rate=1e-3, clip_range=0.2, use_sde=True, sde_sample_freq=4),
                         n_envs=4, tasks=(PENDULUM,), source=_ZOO.format("ppo", "208b6fdf")),
    "sac": Sb3Method("SAC"),
    "sac_zoo": Sb3Method("SAC", dict(learning_rate=1e-3), tasks=(PENDULUM,),
                         source=_ZOO.format("sac", "c94924e5")),
    "tiles": TilesMethod(),
}
if hasattr(Agent, "refine"):  # the refined state grid, on the same data set as "cvq"
    METHODS["cvq_refined"] = CvqMethod(
        "cvq", train=lambda agent, data: getattr(agent, "refine")(data),
        source="the paper's settings, then Agent.refine's defaults")

#: The plans: tiers run in this order (most valuable first, so that an interrupted bench has
#: the key comparisons), each (method, tasks or None for all, largest budget, seeds or None).
PLANS: Dict[str, List[Tuple[str, Optional[Tuple[str, ...]], int, Optional[Tuple[int, ...]]]]] = {
    "default": [
        ("cvq", None, 400_000, None), ("tabular", None, 400_000, None), ("cvq_refined", None, 400_000, None),
        ("sac", (BALLCHASE,), 25_000, (0,)),
        ("ppo", TASKS_ORDER[:3], 100_000, None), ("ppo_zoo", None, 100_000, None),
        # one SAC seed on every task first, then the other seeds
        ("sac_zoo", None, 25_000, (0,)), ("sac", (MOUNTAINCAR,), 25_000, (0,)),
        ("sac", (BALLCHASE,), 25_000, (1,)), ("sac", (PENDULUM,), 25_000, (0,)),
        ("sac", (BALLCHASE,), 25_000, (2,)), ("sac_zoo", None, 25_000, (1, 2)),
        ("sac", (MOUNTAINCAR, PENDULUM), 25_000, (1, 2)),
        ("sac", (BALLCHASE,), 100_000, (0,)),
        ("tiles", None, 400_000, (0,)), ("tiles", None, 400_000, (1, 2)),
        # the shoot task at the pipeline's frames, seed 0 (bench/peers_shoot.py)
        ("sac", (BALLSHOOT,), SHOOT_FRAMES, (0,)),
    ],
    "tiles": [("tiles", None, 400_000, (0,)), ("tiles", None, 400_000, (1, 2))],
    "full": [(m, None, 400_000, None) for m in ("cvq", "tabular", "cvq_refined", "ppo", "ppo_zoo", "sac_zoo", "sac",
                                                 "tiles")],
}
_COST_MS = {"sac": 11.0, "sac_zoo": 11.0, "ppo": 0.6, "ppo_zoo": 0.6, "cvq": 0.2, "tabular": 0.2,
            "cvq_refined": 0.25, "tiles": 1.0}


def method_applies(name: str, task: str) -> bool:
    spec = METHODS[name]
    return (spec.tasks is None or task in spec.tasks) and task not in getattr(spec, "skip_tasks", ())


# ----------------------------------------------------------------------------------------
# results
# ----------------------------------------------------------------------------------------
def result_path(out: Path, task: str, method: str, seed: int, frames: int) -> Path:
    return out / "runs" / f"{TASKS[task].slug}__{method}__seed{seed}__{frames}.json"


def _base_record(task: str, method: str, seed: int, frames: int) -> Dict[str, Any]:
    spec = METHODS[method]
    return {"task": task, "method": method, "seed": seed, "frames": frames, "source": spec.source,
            "loadavg_start": list(os.getloadavg())}


# ----------------------------------------------------------------------------------------
# running one (task, method, seed) to its checkpoints
# ----------------------------------------------------------------------------------------
def run_cvq(out: Path, task: str, methods: Sequence[str], seed: int, checkpoints: Sequence[int]) -> None:
    """The cvq-family ``methods`` on ONE data set per budget (the paper gives the same
    experiences to both methods); each method's ``experience_s`` is that data set's."""
    t = TASKS[task]
    a = Args()
    previous = None
    for frames in sorted(checkpoints):
        clock = Clock()
        env = TimedEnv(t.make_train_env(), clock)
        probe = _cvq_agent(env, "cvq", seed, a)
        t0 = time.perf_counter()
        data = collect(env, frames, seed=seed, state_grid=probe.state_grid, timing=True, timeout=a.timeout,
                       hysteresis=a.hysteresis, progress=False, collection=CollectionSpec())
        collect_s = time.perf_counter() - t0
        env.close()
        nested = None if previous is None else bool(
            len(previous) <= len(data) and np.array_equal(previous.x, data.x[:len(previous)])
            and np.array_equal(previous.u, data.u[:len(previous)]))
        previous = data
        for method in methods:
            spec: CvqMethod = METHODS[method]
            rec = _base_record(task, method, seed, frames)
            agent = _cvq_agent(env, spec.method, seed, a)
            t0 = time.perf_counter()
            hist = agent.fit(data, max_sweeps=a.max_sweeps, patience=a.patience)
            extra = spec.train(agent, data) if spec.train is not None else None
            fit_s = time.perf_counter() - t0
            t0 = time.perf_counter()
            metrics = t.evaluate(agent, seed)
            rec.update({"experience_s": clock.env_s, "learning_s": collect_s - clock.env_s + fit_s,
                        "collect_s": collect_s, "fit_s": fit_s, "eval_s": time.perf_counter() - t0,
                        "frames_learned": frames, "experiences": len(data), "nested": nested,
                        "sweeps": hist["sweeps"], "converged": hist["converged"], "metrics": metrics,
                        "shared_data_with": [m for m in methods if m != method],
                        "settings": {"state_num": 9, "action_num": 5, "alpha": a.alpha, "gamma": a.gamma,
                                     "timeout": a.timeout, "hysteresis": a.hysteresis,
                                     "max_sweeps": a.max_sweeps, "patience": a.patience}})
            if extra is not None:
                rec["train_extra"] = {k: v for k, v in dict(extra).items()
                                      if isinstance(v, (int, float, str, bool))}
            write_result(result_path(out, task, method, seed, frames), rec)


def _cvq_agent(env, method: str, seed: int, a: Args) -> Agent:
    return Agent(env.observation_space, env.action_space, state_num=9, action_num=5, method=method,
                 alpha=a.alpha, gamma=a.gamma, seed=seed, timing=True, timeout=a.timeout,
                 hysteresis=a.hysteresis)


def run_sb3(out: Path, task: str, method: str, seed: int, checkpoints: Sequence[int]) -> None:
    import stable_baselines3 as sb3
    import torch
    from stable_baselines3.common.env_util import make_vec_env

    torch.set_num_threads(1)
    spec: Sb3Method = METHODS[method]
    t = TASKS[task]
    clock = Clock()
    make = (lambda: ballshoot_train_env(seed)) if task == BALLSHOOT else t.make_train_env
    venv = make_vec_env(lambda: TimedEnv(make(), clock), n_envs=spec.n_envs, seed=seed)
    model = getattr(sb3, spec.algo)("MlpPolicy", venv, seed=seed, device="cpu", verbose=0, **spec.kwargs)

    def on_checkpoint(model, frames: int, elapsed: float, learned: int) -> float:
        t0 = time.perf_counter()
        metrics = t.evaluate(model, seed)
        eval_s = time.perf_counter() - t0
        rec = _base_record(task, method, seed, frames)
        rec.update({"experience_s": clock.env_s, "learning_s": elapsed - clock.env_s, "eval_s": eval_s,
                    "frames_collected": int(model.num_timesteps), "frames_learned": int(learned),
                    "n_envs": spec.n_envs, "metrics": metrics,
                    "settings": {"algo": spec.algo, "policy": "MlpPolicy", **spec.kwargs}})
        write_result(result_path(out, task, method, seed, frames), rec)
        return eval_s

    model.learn(total_timesteps=max(checkpoints), callback=sb3_checkpoints(checkpoints, on_checkpoint))
    venv.close()


def plan_runs(plan: str, tasks: Sequence[str], methods: Sequence[str], seeds: Sequence[int],
              checkpoints: Sequence[int]) -> List[Tuple[str, str, int, List[int]]]:
    """(task, method, seed, checkpoints) in the plan's order. A run that a later tier extends
    to a larger budget appears twice; the second time only its missing checkpoints count, and
    it is retrained from the start (cheaper than keeping every model and replay buffer)."""
    runs: List[Tuple[str, str, int, List[int]]] = []
    for method, tier_tasks, cap, tier_seeds in PLANS[plan]:
        if method not in methods or method not in METHODS:
            continue
        for task in tasks:
            if (tier_tasks is not None and task not in tier_tasks) or not method_applies(method, task):
                continue
            for seed in seeds:
                cps = [c for c in checkpoints if c <= cap]
                if cps and (tier_seeds is None or seed in tier_seeds):
                    runs.append((task, method, seed, cps))
    return runs


def _merge_cvq(runs):
    """cvq-family runs of one (task, seed, budgets) become one job on one data set."""
    jobs: List[Tuple[str, List[str], int, List[int]]] = []
    where: Dict[Tuple[str, int, Tuple[int, ...]], int] = {}
    for task, method, seed, cps in runs:
        key = (task, seed, tuple(cps))
        if METHODS[method].family == "cvq" and key in where:
            jobs[where[key]][1].append(method)
            continue
        if METHODS[method].family == "cvq":
            where[key] = len(jobs)
        jobs.append((task, [method], seed, list(cps)))
    return jobs


def run_all(out: Path, runs, resume: bool) -> None:
    total = sum(_COST_MS.get(m, 1.0) * max(c) for _, m, _, c in runs) / 1000
    print(f"{len(runs)} runs, estimated {total / 60:.0f} min of training (+ evaluation) on an idle core; "
          f"load {os.getloadavg()}", flush=True)
    for task, methods, seed, cps in _merge_cvq(runs):
        missing = {m: [c for c in cps if not (resume and result_path(out, task, m, seed, c).exists())]
                   for m in methods}
        methods = [m for m in methods if missing[m]]
        if not methods:
            continue
        # A run reaches its checkpoints in one go: redo it up to the last missing one.
        last = max(max(missing[m]) for m in methods)
        cps_run = [c for c in cps if c <= last]
        t0 = time.perf_counter()
        print(f"{_dt.datetime.now():%H:%M:%S} {task} {'+'.join(methods)} seed {seed} to {cps_run} ...", flush=True)
        if METHODS[methods[0]].family == "cvq":
            run_cvq(out, task, methods, seed, cps_run)
        elif METHODS[methods[0]].family == "tiles":
            import peers_tiles

            peers_tiles.run(out, task, methods[0], seed, cps_run, result_path, _base_record)
        else:
            run_sb3(out, task, methods[0], seed, cps_run)
        print(f"   done in {time.perf_counter() - t0:.0f} s, load {os.getloadavg()}", flush=True)


# ----------------------------------------------------------------------------------------
# report: table and figure from the JSON files
# ----------------------------------------------------------------------------------------
def _groups(results) -> Dict[Tuple[str, str, int], List[Dict[str, Any]]]:
    g: Dict[Tuple[str, str, int], List[Dict[str, Any]]] = {}
    for r in results:
        g.setdefault((r["task"], r["method"], r["frames"]), []).append(r)
    return g


def _method_order(m: str) -> Tuple[int, str]:
    order = ["cvq", "cvq_refined", "tabular", "tiles", "sac", "sac_zoo", "ppo", "ppo_zoo"]
    return (order.index(m) if m in order else len(order), m)


def format_table(results) -> str:
    g = _groups(results)
    lines = []
    for task in TASKS_ORDER:
        t = TASKS[task]
        keys = sorted((k for k in g if k[0] == task), key=lambda k: (_method_order(k[1]), k[2]))
        if not keys:
            continue
        lines += [f"### {task}", ""]
        head = ["method", "frames", "seeds"] + [c for c, _ in t.columns] + ["experience s", "learning s"]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for k in keys:
            rs = g[k]
            cells = [k[1], f"{k[2] // 1000}k", str(len(rs))]
            cells += [cell([r["metrics"].get(c) for r in rs], fmt) for c, fmt in t.columns]
            cells += [cell([r["experience_s"] for r in rs], "{:.1f}"), cell([r["learning_s"] for r in rs], "{:.1f}")]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


_STYLE = {"cvq": ("C0", "-"), "cvq_refined": ("C9", "-"), "tabular": ("C1", "-"), "sac": ("C2", "-"),
          "sac_zoo": ("C2", "--"), "ppo": ("C3", "-"), "ppo_zoo": ("C3", "--"), "tiles": ("C4", "-")}


def _series(rs_by_frames, metric: str):
    """(frames, wall s, mean, min, max) over seeds, budgets where the metric is defined."""
    rows = []
    for frames, rs in rs_by_frames:
        v = [r["metrics"].get(metric) for r in rs]
        v = [x for x in v if x is not None]
        if v:
            wall = float(np.mean([r["experience_s"] + r["learning_s"] for r in rs]))
            rows.append((frames, wall, float(np.mean(v)), float(np.min(v)), float(np.max(v))))
    return np.array(rows).reshape(-1, 5)


def plot(results, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = _groups(results)
    panels = [(task, metric) for task in TASKS_ORDER if any(k[0] == task for k in g)
              for metric in TASKS[task].plotted]
    fig, axes = plt.subplots(len(panels), 2, figsize=(10, 2.9 * len(panels)), squeeze=False)
    for row, (task, metric) in enumerate(panels):
        for m in sorted({k[1] for k in g if k[0] == task}, key=_method_order):
            ks = sorted((k for k in g if k[0] == task and k[1] == m), key=lambda k: k[2])
            d = _series([(k[2], g[k]) for k in ks], metric)
            if not len(d):
                continue
            for col in (0, 1):
                color, ls = _STYLE.get(m, ("k", ":"))
                axes[row, col].errorbar(d[:, col], d[:, 2], yerr=[d[:, 2] - d[:, 3], d[:, 4] - d[:, 2]],
                                        marker="o", capsize=3, label=m, color=color, linestyle=ls)
        for col, xl in enumerate(("frames of experience", "training wall time (s): experience + learning")):
            ax = axes[row, col]
            ax.set_xscale("log")
            ax.set_xlabel(xl, fontsize=8)
            ax.set_ylabel(metric.replace("_", " "), fontsize=8)
            ax.set_title(task, fontsize=9)
            ax.grid(alpha=0.3)
        budgets = sorted({k[2] for k in g if k[0] == task})
        axes[row, 0].set_xticks(budgets, [f"{b // 1000}k" for b in budgets])
        axes[row, 0].minorticks_off()
        axes[row, 0].legend(fontsize=7, loc="best")
    fig.suptitle("cvq beside SB3: mean over seeds, bars from min to max", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def report(out: Path, figure: Optional[Path] = None) -> str:
    results = load_results(out / "runs")
    if not results:
        raise SystemExit(f"no results under {out / 'runs'}")
    table = format_table(results)
    dates = sorted(r["date"] for r in results)
    loads = [r["loadavg_start"][0] for r in results] + [r["loadavg_end"][0] for r in results]
    head = (f"Bench `bench/peers.py`, {len(results)} evaluated checkpoints, {dates[0][:16]} to {dates[-1][:16]} "
            f"UTC, host with {results[0]['cpus']} cores (shared; 1-min load {min(loads):.1f}-{max(loads):.1f}); "
            f"versions {results[-1]['versions']}. Mean ± std over seeds.\n")
    (out / "peers.md").write_text(head + "\n" + table)
    plot(results, out / "peers.png")
    if figure is not None:
        plot(results, figure)
    return head + "\n" + table


def main(argv: Optional[Sequence[str]] = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/peers", help="folder for runs/*.json, peers.md, peers.png")
    ap.add_argument("--tasks", default=",".join(TASKS_ORDER[:3]))
    ap.add_argument("--task", choices=sorted(TASK_NAMES), default=None,
                    help="one named task instead of --tasks: shoot (cvq/BallShoot-v0 at the frames of "
                         "cvq reproduce --task shoot, SAC only; see bench/peers_shoot.py)")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--seeds", default=",".join(map(str, SEEDS)))
    ap.add_argument("--checkpoints", default=",".join(map(str, CHECKPOINTS)), help="frame budgets")
    ap.add_argument("--plan", choices=sorted(PLANS), default="default", help="which budgets to cut")
    ap.add_argument("--no-resume", action="store_true", help="redo runs whose JSON exists")
    ap.add_argument("--report", action="store_true", help="only rebuild the table and figure")
    ap.add_argument("--figure", type=Path, default=None, help="also write the figure here (e.g. docs/peers.png)")
    ap.add_argument("--json", type=Path, default=None, metavar="PATH",
                    help="also write every record and its provenance to PATH (the input of "
                         "python -m cvq.paper.results)")
    a = ap.parse_args(argv)
    out = Path(a.out)
    if not a.report:
        tasks = [TASK_NAMES[a.task]] if a.task else [s for s in a.tasks.split(",") if s]
        methods = [s for s in a.methods.split(",") if s]
        for name, known in (("task", TASKS), ("method", METHODS)):
            unknown = [x for x in (tasks if name == "task" else methods) if x not in known]
            if unknown:
                raise SystemExit(f"unknown {name} {unknown}; known: {list(known)}")
        runs = plan_runs(a.plan, tasks, methods, [int(s) for s in a.seeds.split(",")],
                         sorted(int(c) for c in a.checkpoints.split(",")))
        run_all(out, runs, resume=not a.no_resume)
    print(report(out, a.figure))
    if a.json is not None:
        print(f"wrote {write_bench_json(a.json, 'bench/peers.py', load_results(out / 'runs'))}")


if __name__ == "__main__":
    main()
