"""cvq on the classic-control suite, beside tile coding, DQN/SAC and offline deep RL.

    python3 -m venv --system-site-packages /work/venvs/classic
    /work/venvs/classic/bin/pip install -e '.[classic]'   # SB3, d3rlpy, mushroom-rl (torch)
    PYTHONPATH=python nohup nice -n 19 /work/venvs/classic/bin/python bench/classic.py \\
        --out runs/classic > runs/classic.log 2>&1 &
    PYTHONPATH=python python bench/classic.py --out runs/classic --report   # table -> classic.md

Tasks: CartPole-v1, Acrobot-v1, MountainCar-v0 (Discrete actions), MountainCarContinuous-v0
and Pendulum-v1 (Box actions). Every policy is evaluated by the same code: 20 greedy episodes
on the reset seeds 10000-10019 (``_common.eval_episodes``); a cell is the mean over the
bench's seeds 0-2 of each seed's mean return. Settings are a priori (documented defaults or
the paper's), nothing is tuned here.

Methods (:data:`METHODS`; ``classic_peers.py`` holds the non-cvq runners):

* ``cvq``: ``cvq.Agent`` (multilinear grid, the paper's ContinuousQ), the paper's setting (9
  representative states per axis, 5 representative actions per axis on Box actions, alpha
  0.2, gamma 0.9 per update interval, the update timing of sec. 3.3 with timeout 30 and
  hysteresis 0.01). Offline, as the paper learns: ``cvq.data.collect`` (random actions held
  until the update time) then ``Agent.fit``. On a Discrete task, until the core has Discrete
  action sets, the agent sees the actions as the Box [0, n - 1] with n representative actions
  (the integers) through :class:`DiscreteAsBox`, which rounds the blended greedy action of eq.
  6-7; the data set then draws its random actions among the n integers
  (``explore="representative"``), so every recorded action is an executed one.
* ``cvq_online``: the same agent learning online with ``Agent.learn`` (its default schedule,
  epsilon 1.0 to 0.5). Box tasks only until Discrete lands: the relaxation's uniform random
  actions are rounded by the env but learned as drawn.
* ``cvq_recipe2``: ``cvq.recipes``' family recipe learning online with memory and optimism
  (``classic_online.py``), evaluated at the checkpoints 5k-100k: its record's ``curve``.
  ``cvq_recipe`` names the first round's records (recipes frozen in commit 5680948): kept in
  the reports, rerun only from that commit.
* ``cvq_discrete`` and ``cvq_simplex``: the core's Discrete action sets and simplex grids, run on the same data
  set as ``cvq`` once :func:`has_discrete` / :func:`has_simplex` find them (a Discrete
  action space in ``cvq.Agent``; ``interpolation="simplex"``); until then the report lists the
  cells as skipped with that reason.
* ``tiles``: mushroom-rl's ``TrueOnlineSARSALambda`` on ``Tiles`` features (online); ``dqn``
  (Discrete tasks) and ``sac`` (Box tasks): SB3 defaults (online); ``bc``, ``iql``, ``cql``:
  d3rlpy trained offline on the per-frame transitions of the *same* random run that gave
  ``cvq`` its data set (see ``classic_peers.py``).

The data set: one random run per (task, seed, budget), cached under ``<out>/data/``. cvq
learns from its *experiences* (one per update interval: the state at the interval's start, the
action held through it, the summed reward, the state at its end); d3rlpy learns from the
*frames* of the same run (every step's observation, the held action, its reward, terminal and
time-limit flags): the same states, actions and rewards, cut per frame instead of per
interval. Budgets of 25k, 100k and 400k frames are separate runs of ``collect`` with the same
seed, so the smaller data sets are prefixes of the larger ones.

Unbounded observations (CartPole-v1's two velocities; the recipe of :func:`cartpole_bounds`):
a grid needs finite bounds per axis, given to ``cvq.Agent`` as ``observation_low/high``
(values outside are clamped to the box: an observation beyond a bound counts as the bound).
Position-like axes take the task's termination window (cart |x| <= 2.4 m, pole |theta| <= 12
deg); a velocity takes the largest speed reachable inside that window, sqrt(2 a d) for the
window's width d and the largest acceleration a the dynamics allow while the episode goes on:
for the pole, the largest angular acceleration of CartPole's equations at |theta| <= 12 deg
under the 10 N push (17.5 rad/s^2, over 0.42 rad: 3.83 rad/s); for the cart, the acceleration
the pole survives for long, g tan(12 deg) = 2.08 m/s^2 (a steadier push tips the pole past 12
deg), over 4.8 m: 4.47 m/s. Chosen from the physics, not from results; the tile coder uses the
same box. The other tasks' Box spaces are bounded.

Wall time, as in peers.py: ``experience s`` is the time inside the env's step/reset,
``learning s`` the rest of training (collection bookkeeping + fit for offline cvq; the
gradient steps for d3rlpy, whose data are the cvq run's: its ``experience s`` is that run's).
Evaluation is excluded. Torch runs on one thread. ``--plan`` orders the cells cheapest and
most informative first (one seed on every task before more seeds); every cell's JSON is
written when it is evaluated, and a rerun skips finished cells.
"""
from __future__ import annotations

import os

# One BLAS thread, set before numpy loads: the tile coder's dense dot products otherwise spin
# OpenBLAS threads on the shared cores (measured: 17 ms a frame instead of well under 1 ms).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import datetime as _dt
import inspect
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import gymnasium as gym
import numpy as np

import cvq
from cvq.agent import Agent
from cvq.data import Dataset, collect
from cvq.paper.experiment import Args

from _common import Clock, TimedEnv, eval_episodes, load_results, write_bench_json, write_result  # noqa: E402

SEEDS = (0, 1, 2)
BUDGETS = (25_000, 100_000, 400_000)


# ----------------------------------------------------------------------------------------
# tasks
# ----------------------------------------------------------------------------------------
def cartpole_bounds(env: gym.Env) -> Tuple[np.ndarray, np.ndarray]:
    """Per-axis grid bounds for CartPole from its termination window and physics (see the
    module docstring): (x, x_dot, theta, theta_dot)."""
    u = env.unwrapped
    x_max, th_max = float(u.x_threshold), float(u.theta_threshold_radians)
    # largest angular acceleration of the pole at |theta| = th_max, pushed the other way
    th_acc = (u.gravity * math.sin(th_max) + math.cos(th_max) * u.force_mag / u.total_mass) / (
        u.length * (4.0 / 3.0 - u.masspole * math.cos(th_max) ** 2 / u.total_mass))
    th_dot = math.sqrt(2.0 * th_acc * 2.0 * th_max)
    x_dot = math.sqrt(2.0 * u.gravity * math.tan(th_max) * 2.0 * x_max)
    high = np.array([x_max, x_dot, th_max, th_dot])
    return -high, high


@dataclass(frozen=True)
class Task:
    env_id: str
    slug: str
    threshold: float
    """the return at which the task counts as solved (the targets of docs/classic.md)"""
    bounds: Optional[Callable[[gym.Env], Tuple[np.ndarray, np.ndarray]]] = None
    """grid bounds for unbounded observation axes (None: the Box's own)"""

    def make(self) -> gym.Env:
        return gym.make(self.env_id)

    @property
    def discrete(self) -> bool:
        e = self.make()
        try:
            return isinstance(e.action_space, gym.spaces.Discrete)
        finally:
            e.close()

    def observation_box(self, env: gym.Env) -> Tuple[np.ndarray, np.ndarray]:
        if self.bounds is not None:
            return self.bounds(env)
        return (np.asarray(env.observation_space.low, dtype=np.float64),
                np.asarray(env.observation_space.high, dtype=np.float64))


TASKS: Dict[str, Task] = {t.env_id: t for t in (
    Task("CartPole-v1", "cartpole", 475.0, cartpole_bounds),
    Task("Acrobot-v1", "acrobot", -100.0),
    Task("MountainCar-v0", "mountaincar", -110.0),
    Task("MountainCarContinuous-v0", "mountaincarcont", 90.0),
    Task("Pendulum-v1", "pendulum", -200.0),
)}


class DiscreteAsBox(gym.ActionWrapper):
    """A Discrete(n) env seen as the Box [0, n - 1]: the action is rounded to the nearest
    integer (the relaxation cvq's multilinear agent uses until the core has Discrete sets)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.n = int(env.action_space.n)
        self.action_space = gym.spaces.Box(0.0, float(self.n - 1), (1,), dtype=np.float32)

    def action(self, action):
        return int(np.clip(np.rint(np.asarray(action, dtype=np.float64).reshape(-1)[0]), 0, self.n - 1))


class Rounded:
    """A Box-action predictor acting on the Discrete env: ``predict`` rounds as
    :class:`DiscreteAsBox` does."""

    def __init__(self, predictor: Any, n: int) -> None:
        self.predictor, self.n = predictor, n

    def predict(self, obs, deterministic: bool = True):
        a = self.predictor.predict(obs, deterministic=deterministic)[0]
        return int(np.clip(np.rint(np.asarray(a, dtype=np.float64).reshape(-1)[0]), 0, self.n - 1)), None


class FrameRecorder(gym.Wrapper):
    """Keeps every frame of a run (observation, executed action, reward, terminal, time
    limit) for the offline peers: the same run cvq's ``collect`` cuts into experiences."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.frames: Dict[str, list] = {k: [] for k in ("obs", "action", "reward", "terminal", "timeout")}
        self._obs = None

    def reset(self, **kw):
        obs, info = self.env.reset(**kw)
        self._obs = obs
        return obs, info

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        for k, v in zip(self.frames, (self._obs, action, r, term, trunc and not term)):
            self.frames[k].append(np.array(v, copy=True))
        self._obs = obs
        return obs, r, term, trunc, info

    def arrays(self) -> Dict[str, np.ndarray]:
        f = {k: np.asarray(v) for k, v in self.frames.items()}
        if len(f["terminal"]) and not (f["terminal"][-1] or f["timeout"][-1]):
            f["timeout"][-1] = True  # the budget cut the last episode: a time limit, not a terminal
        return f


# ----------------------------------------------------------------------------------------
# cvq: the paper's agent, and the hooks for the core's Discrete sets and simplex grids
# ----------------------------------------------------------------------------------------
def has_discrete() -> bool:
    """HOOK: does ``cvq.Agent`` take a Discrete action space (eq. 5 with one-hot actions)?"""
    try:
        Agent(gym.spaces.Box(0.0, 1.0, (1,)), gym.spaces.Discrete(2), state_num=2)
        return True
    except (ValueError, TypeError):
        return False


def has_simplex() -> bool:
    """HOOK: does ``cvq.Agent`` (or ``cvq.Grid``) take ``interpolation="simplex"``?"""
    return "interpolation" in inspect.signature(Agent).parameters


#: the queries timed by :func:`query_cost`: the contribution values alone (eq. 2-3, or the
#: simplex's n + 1) and the learner's queries, each on a batch of states through the Python API
QUERIES = ("weights", "q_value", "greedy_action", "max_q", "update")


def query_cost(ns: Sequence[int] = range(2, 9), per_axis: int = 4, rounds: int = 100,
               call_s: float = 2e-4, max_batch: int = 500) -> List[Dict[str, Any]]:
    """Microseconds per state of each query in :data:`QUERIES` (eq. 2-3, 5, 6-7, 8, 9) on a
    ContinuousQ over ``per_axis`` points per axis, n = 2 ... 8 axes and one 5-point action
    axis, a seeded random table (greedy actions differ between vertices, as after learning);
    multilinear against simplex: the same random batch, the best of ``rounds`` calls of each,
    the two kinds alternating call by call (docs/classic.md gives the target ratio at n = 6). A call's batch is sized so that the call lasts about ``call_s`` (0.2 ms), well
    inside a scheduler time slice: on a loaded machine some calls of each kind then run
    unpreempted and the best is the query's own cost. Calls of a fixed 2000 updates (the
    earlier ``update_cost``) outlasted a slice from n = 6 on, so each also timed the other
    processes' slices: the 15x jump from n = 5 to n = 6 it showed."""
    rng = np.random.default_rng(0)
    actions = cvq.Grid([0.0], [1.0], 5)
    rows = []
    for n in ns:
        x, x_next = rng.random((max_batch, n)), rng.random((max_batch, n))
        u, r = rng.random((max_batch, 1)), rng.random(max_batch)
        learners = {}
        for kind in ("multilinear", "simplex"):
            learners[kind] = cvq.ContinuousQ(cvq.Grid(np.zeros(n), np.ones(n), per_axis, interpolation=kind),
                                             actions, alpha=0.2, gamma=0.9)
            learners[kind].q = np.random.default_rng(n).uniform(-1, 1, learners[kind].q.shape)
        calls = {"weights": lambda l, b: l.state_grid.weights(x[:b]),
                 "q_value": lambda l, b: l.q_value(x[:b], u[:b]),
                 "greedy_action": lambda l, b: l.greedy_action(x[:b]), "max_q": lambda l, b: l.max_q(x[:b]),
                 "update": lambda l, b: l.update_batch(x[:b], u[:b], r[:b], x_next[:b])}

        def seconds(q: str, learner: Any, b: int) -> float:
            t0 = time.perf_counter()
            calls[q](learner, b)
            return time.perf_counter() - t0

        row: Dict[str, Any] = {"n": n, "vertices": per_axis ** n}
        for q in QUERIES:
            # the batch from the slower kind's best of a few calls of 16 states
            per_state = min(seconds(q, learners["multilinear"], 16) for _ in range(5)) / 16
            b = int(min(max(call_s / per_state, 16), max_batch))
            best = dict.fromkeys(learners, math.inf)
            for _ in range(rounds):
                for kind, learner in learners.items():
                    best[kind] = min(best[kind], seconds(q, learner, b) / b)
            row[q] = {"multilinear_us": best["multilinear"] * 1e6, "simplex_us": best["simplex"] * 1e6,
                      "ratio": best["multilinear"] / best["simplex"], "batch": b}
        rows.append(row)
    return rows


def format_query_cost(rows: Sequence[Dict[str, Any]]) -> str:
    """The per-n ratios multilinear / simplex of :func:`query_cost`, one column per query."""
    lines = ["| n | vertices | " + " | ".join(QUERIES) + " |", "|---|---|" + "---|" * len(QUERIES)]
    for row in rows:
        lines.append(f"| {row['n']} | {row['vertices']} | " + " | ".join(
            f"{row[q]['multilinear_us']:.2f} / {row[q]['simplex_us']:.2f} = {row[q]['ratio']:.1f}x"
            for q in QUERIES) + " |")
    return "\n".join(lines)


SKIP_REASONS = {
    "cvq_discrete": (has_discrete, "this cvq.Agent takes no Discrete action space"),
    "cvq_simplex": (has_simplex, 'this cvq.Agent takes no interpolation="simplex"'),
}


def cvq_settings(task: Task, method: str) -> Dict[str, Any]:
    a = Args()
    return {"state_num": 9, "action_num": 5, "alpha": a.alpha, "gamma": a.gamma, "timing": True,
            "timeout": 5 if method == "cvq_timeout5" else a.timeout, "hysteresis": a.hysteresis,
            "max_sweeps": a.max_sweeps, "patience": a.patience,
            **({"interpolation": "simplex"} if method == "cvq_simplex" else {})}


def cvq_agent(task: Task, env: gym.Env, method: str, seed: int) -> Agent:
    """The agent of ``method`` on ``env`` (the raw task env, or DiscreteAsBox around it)."""
    s = cvq_settings(task, method)
    low, high = task.observation_box(env)
    kw = {k: s[k] for k in ("alpha", "gamma", "timing", "timeout", "hysteresis")}
    if "interpolation" in s:
        kw["interpolation"] = s["interpolation"]
    space = env.action_space
    if isinstance(space, gym.spaces.Discrete) or (method == "cvq_discrete"):
        return Agent(env.observation_space, space, state_num=s["state_num"], seed=seed,
                     observation_low=low, observation_high=high, **kw)
    n_act = int(space.high[0] - space.low[0]) + 1 if isinstance(env, DiscreteAsBox) else s["action_num"]
    return Agent(env.observation_space, space, state_num=s["state_num"], action_num=n_act, seed=seed,
                 observation_low=low, observation_high=high, **kw)


def data_path(out: Path, task: Task, seed: int, frames: int, method: str = "cvq") -> Path:
    timeout = cvq_settings(task, method)["timeout"]
    tag = "" if timeout == Args().timeout else f"__timeout{timeout}"
    return out / "data" / f"{task.slug}__seed{seed}__{frames}{tag}"


def random_data(out: Path, task: Task, seed: int, frames: int,
                method: str = "cvq") -> Tuple[Dataset, Dict[str, np.ndarray], Dict[str, Any]]:
    """The random run of (task, seed, frames): cvq's experiences and the same run's frames,
    collected once and cached (``<out>/data/``), with the run's timings. The update timing
    is ``method``'s (only ``cvq_timeout5`` differs: its own data set)."""
    base = data_path(out, task, seed, frames, method)
    exp_file, frame_file, meta_file = (base.with_suffix(s) for s in (".cvq.npz", ".frames.npz", ".json"))
    if exp_file.exists() and frame_file.exists() and meta_file.exists():
        import json

        return (Dataset.load(exp_file), dict(np.load(frame_file)), json.loads(meta_file.read_text()))
    clock = Clock()
    rec = FrameRecorder(TimedEnv(task.make(), clock))
    env: gym.Env = DiscreteAsBox(rec) if task.discrete else rec
    probe = cvq_agent(task, env, method, seed)
    s = cvq_settings(task, method)
    kw = {"explore": "representative", "action_grid": probe.action_grid} if task.discrete else {}
    t0 = time.perf_counter()
    data = collect(env, frames, seed=seed, state_grid=probe.state_grid, timing=True, timeout=s["timeout"],
                   hysteresis=s["hysteresis"], progress=False, **kw)
    collect_s = time.perf_counter() - t0
    env.close()
    f = rec.arrays()
    timing = {"experience_s": clock.env_s, "collect_s": collect_s, "frames": int(len(f["reward"])),
              "experiences": len(data), "episodes": int(f["terminal"].sum() + f["timeout"].sum())}
    base.parent.mkdir(parents=True, exist_ok=True)
    data.save(exp_file)
    np.savez(frame_file, **f)
    import json

    meta_file.write_text(json.dumps(timing))
    return data, f, timing


def _cvq_predictor(task: Task, agent: Agent):
    """The agent itself, or on a Discrete task seen as a Box, the agent with rounding."""
    if task.discrete and isinstance(agent.action_space, gym.spaces.Box):
        return Rounded(agent, int(agent.action_grid.shape[0]))
    return agent


#: the cvq methods that meet a Discrete task as a Discrete action set (Grid.discrete), not as
#: the rounded Box of DiscreteAsBox; cvq and cvq_timeout5 keep the relaxation they were run with
_ON_SETS = ("cvq_discrete", "cvq_simplex")


def run_cvq_offline(out: Path, task: Task, method: str, seed: int, frames: int) -> Dict[str, Any]:
    data, _, timing = random_data(out, task, seed, frames, "cvq_timeout5" if method == "cvq_timeout5" else "cvq")
    env = task.make()
    if task.discrete and method not in _ON_SETS:
        env = DiscreteAsBox(env)
    agent = cvq_agent(task, env, method, seed)
    env.close()
    s = cvq_settings(task, method)
    t0 = time.perf_counter()
    hist = agent.fit(data, max_sweeps=s["max_sweeps"], patience=s["patience"])
    fit_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    metrics = eval_episodes(task.env_id, _cvq_predictor(task, agent))
    return {"experience_s": timing["experience_s"], "learning_s": timing["collect_s"] - timing["experience_s"] + fit_s,
            "fit_s": fit_s, "eval_s": time.perf_counter() - t0, "frames_learned": frames, "experiences": len(data),
            "sweeps": hist["sweeps"], "converged": hist["converged"], "metrics": metrics, "settings": s,
            "data": data_path(out, task, seed, frames, method if method == "cvq_timeout5" else "cvq").name}


def run_cvq_online(out: Path, task: Task, method: str, seed: int, frames: int) -> Dict[str, Any]:
    clock = Clock()
    env = TimedEnv(task.make(), clock)
    agent = cvq_agent(task, env, "cvq", seed)
    t0 = time.perf_counter()
    agent.learn(env, frames)
    learn_s = time.perf_counter() - t0
    env.close()
    t0 = time.perf_counter()
    metrics = eval_episodes(task.env_id, agent)
    return {"experience_s": clock.env_s, "learning_s": learn_s - clock.env_s, "eval_s": time.perf_counter() - t0,
            "frames_learned": frames, "metrics": metrics,
            "settings": {**cvq_settings(task, "cvq"), "learn": "Agent.learn defaults (epsilon 1.0 to 0.5)"}}


def run_cvq_recipe(out: Path, task: Task, method: str, seed: int, frames: int) -> Dict[str, Any]:
    """``cvq.recipes`` online with memory, evaluated at the checkpoints up to ``frames``
    (``classic_online.run_cell``: the record carries ``curve``)."""
    import classic_online

    if method != classic_online.METHOD:
        raise ValueError(f"{method} was the first round of recipes: rerun it from commit 5680948 "
                         f"(this tree runs {classic_online.METHOD})")
    checkpoints = [c for c in classic_online.CHECKPOINTS if c < frames] + [frames]
    return classic_online.run_cell(task, seed, checkpoints)


# ----------------------------------------------------------------------------------------
# methods, cells and plans
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Method:
    name: str
    run: Callable[[Path, Task, str, int, int], Dict[str, Any]]
    """(out, task, method, seed, frames) -> the cell's record"""
    source: str
    on: str = "all"
    """"all", "discrete" or "box": the tasks it applies to"""

    def applies(self, task: Task) -> bool:
        return self.on == "all" or (self.on == "discrete") == task.discrete


def _peer(fn: str) -> Callable[..., Dict[str, Any]]:
    def run(*args):
        import classic_peers

        return getattr(classic_peers, fn)(*args)
    return run


_PAPER = "the paper's settings (a priori)"
METHODS: Dict[str, Method] = {m.name: m for m in (
    Method("cvq", run_cvq_offline, _PAPER + "; collect + Agent.fit"),
    Method("cvq_timeout5", run_cvq_offline, _PAPER + " but timeout 5 (chosen on Pendulum's tuning seeds 100-102, "
           "docs/classic.md); its own data set"),
    Method("cvq_simplex", run_cvq_offline, _PAPER + ', interpolation="simplex"; the cvq data set'),
    Method("cvq_discrete", run_cvq_offline, _PAPER + "; Discrete action set; the cvq data set", on="discrete"),
    Method("cvq_online", run_cvq_online, _PAPER + "; Agent.learn defaults"),
    Method("cvq_recipe", run_cvq_recipe, "cvq.recipes, first round (frozen in 5680948 after tuning on seed "
           "100), online Agent.learn with memory; learning curve at classic_online.CHECKPOINTS"),
    Method("cvq_recipe2", run_cvq_recipe, "cvq.recipes, second round (tuned on seeds 100-102, "
           "docs/research/recipes.md), online Agent.learn with memory; learning curve at classic_online.CHECKPOINTS"),
    Method("tiles", _peer("run_tiles"), "mushroom-rl TrueOnlineSARSALambda on Tiles (classic_peers.TILES)"),
    Method("bc", _peer("run_d3rlpy"), "d3rlpy BC(Config) defaults; the cvq data set's frames"),
    Method("iql", _peer("run_d3rlpy"), "d3rlpy IQLConfig defaults; the cvq data set's frames", on="box"),
    Method("cql", _peer("run_d3rlpy"), "d3rlpy (Discrete)CQLConfig defaults; the cvq data set's frames"),
    Method("dqn", _peer("run_sb3"), "SB3 2.9 DQN defaults", on="discrete"),
    Method("sac", _peer("run_sb3"), "SB3 2.9 SAC defaults", on="box"),
    Method("dqn_zoo", _peer("run_sb3"), "SB3 DQN, rl-baselines3-zoo's tuned settings (classic_peers.ZOO)",
           on="discrete"),
    Method("sac_zoo", _peer("run_sb3"), "SB3 SAC, rl-baselines3-zoo's tuned settings (classic_peers.ZOO)", on="box"),
)}

Cell = Tuple[str, str, int, int]  # task, method, seed, frames
_ALL = tuple(TASKS)
_CVQ = ("cvq", "cvq_simplex", "cvq_discrete", "cvq_online", "cvq_timeout5")
_CVQ_REPORTED = ("cvq", "cvq_timeout5", "cvq_online", "cvq_discrete", "cvq_simplex")
_DISCRETE = ("CartPole-v1", "Acrobot-v1", "MountainCar-v0")
_BOX = ("MountainCarContinuous-v0", "Pendulum-v1")
#: tiers in running order: (methods, tasks, budgets, seeds)
PLANS: Dict[str, List[Tuple[Tuple[str, ...], Tuple[str, ...], Tuple[int, ...], Tuple[int, ...]]]] = {
    "default": [
        (_CVQ, _ALL, (25_000, 100_000), (0,)),            # seconds to minutes a cell
        (("cvq_recipe2",), _ALL, (100_000,), SEEDS),      # a minute or two a cell, its curve included
        (("tiles",), _ALL, (25_000,), (0,)),              # minutes
        (_CVQ, _ALL, (25_000, 100_000), (1, 2)),
        (("bc", "cql"), _DISCRETE, (100_000,), (0,)),
        (("dqn",), _DISCRETE, (25_000,), (0,)),
        (("bc",), _BOX, (100_000,), (0,)),
        (("tiles",), _ALL, (25_000,), (1, 2)),
        (("iql", "cql"), _BOX, (100_000,), (0,)),       # tens of minutes under load
        (("sac",), _BOX, (25_000,), (0,)),
        (("bc", "cql"), _DISCRETE, (100_000,), (1, 2)),
        (("dqn",), _DISCRETE, (25_000,), (1, 2)),
        (("bc",), _BOX, (100_000,), (1, 2)),
        (_CVQ, _ALL, (400_000,), SEEDS),
        (("dqn",), _DISCRETE, (100_000,), SEEDS),
        (("tiles",), _ALL, (100_000,), SEEDS),
        (("iql", "cql"), _BOX, (100_000,), (1, 2)),
        (("sac",), _BOX, (25_000,), (1, 2)),
    ],
    # the peers with learning curves, cheapest first (tiles: 2 ms a frame on the 2-D tasks, 10 on
    # CartPole's 10^5 features), one seed of each before more seeds (docs/classic.md)
    "peers": [
        (("tiles",), ("MountainCar-v0", "MountainCarContinuous-v0", "Pendulum-v1"), (100_000,), (0,)),
        (("tiles",), ("CartPole-v1", "Acrobot-v1"), (25_000,), (0,)),
        (("dqn_zoo",), _DISCRETE, (100_000,), (0,)),
        (("sac_zoo",), ("Pendulum-v1",), (25_000,), (0,)),
        (("tiles",), ("CartPole-v1", "Acrobot-v1"), (100_000,), (0,)),   # also writes the 25k cell
        (("tiles",), _ALL, (100_000,), (1, 2)),
        (("dqn",), _DISCRETE, (100_000,), (0,)),
        (("iql",), _BOX, (100_000,), (0,)),
        (("sac_zoo",), ("MountainCarContinuous-v0",), (50_000,), (0,)),
        (("dqn_zoo", "dqn"), _DISCRETE, (100_000,), (1, 2)),
    ],
    "full": [(tuple(METHODS), _ALL, BUDGETS, SEEDS)],
}


def plan_cells(plan: str, tasks: Sequence[str], methods: Sequence[str], seeds: Sequence[int],
               budgets_override: Optional[Sequence[int]] = None) -> List[Cell]:
    """The plan's cells in running order, restricted to the given tasks, methods and seeds
    (``budgets_override`` replaces every tier's budgets, e.g. for a smoke run)."""
    cells: List[Cell] = []
    for tier_methods, tier_tasks, budgets, tier_seeds in PLANS[plan]:
        budgets = tuple(budgets_override) if budgets_override else budgets
        for seed in tier_seeds:
            for task in tier_tasks:
                for frames in budgets:
                    for m in tier_methods:
                        c = (task, m, seed, frames)
                        if (m in methods and task in tasks and seed in seeds and c not in cells
                                and METHODS[m].applies(TASKS[task])):
                            cells.append(c)
    return cells


def result_path(out: Path, cell: Cell) -> Path:
    task, method, seed, frames = cell
    return out / "runs" / f"{TASKS[task].slug}__{method}__seed{seed}__{frames}.json"


def skip_reason(method: str) -> Optional[str]:
    found, why = SKIP_REASONS.get(method, (None, ""))
    return None if found is None or found() else why


def run_cells(out: Path, cells: Sequence[Cell], resume: bool = True) -> None:
    skipped: Dict[str, Optional[str]] = {}
    for cell_ in cells:
        task, method, seed, frames = cell_
        if resume and result_path(out, cell_).exists():
            continue
        if method not in skipped:
            skipped[method] = skip_reason(method)
        if skipped[method] is not None:
            continue
        print(f"{_dt.datetime.now():%H:%M:%S} {task} {method} seed {seed} {frames // 1000}k ...", end=" ", flush=True)
        t0 = time.perf_counter()
        rec = {"task": task, "method": method, "seed": seed, "frames": frames, "source": METHODS[method].source,
               "loadavg_start": list(os.getloadavg())}
        rec.update(METHODS[method].run(out, TASKS[task], method, seed, frames))
        rec["cell_s"] = time.perf_counter() - t0
        write_result(result_path(out, cell_), rec)
        print(f"{rec['metrics']['mean_return']:.1f} in {rec['cell_s']:.0f} s (load {os.getloadavg()[0]:.1f})",
              flush=True)


def main(argv: Optional[Sequence[str]] = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/classic"), help="runs/*.json, data/, classic.md")
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--seeds", default=",".join(map(str, SEEDS)))
    ap.add_argument("--plan", choices=sorted(PLANS), default="default", help="tiers to run, in order")
    ap.add_argument("--budgets", default="", help="replace every tier's frame budgets (e.g. 2000 for a smoke run)")
    ap.add_argument("--no-resume", action="store_true", help="redo cells whose JSON exists")
    ap.add_argument("--report", action="store_true", help="only rebuild the table from the JSON files")
    ap.add_argument("--figure", type=Path, default=None, metavar="PATH",
                    help="also write the learning curves' figure here (e.g. docs/classic_curves.png)")
    ap.add_argument("--json", type=Path, default=None, metavar="PATH",
                    help="also write every cell's record and its provenance to PATH (the input of "
                         "python -m cvq.paper.results)")
    ap.add_argument("--update-cost", "--query-cost", action="store_true", dest="query_cost",
                    help="only time queries and updates (eq. 2-3, 5, 6-7, 8, 9), multilinear against simplex, "
                         "n = 2 ... 8 (<out>/query_cost.json); prints us per state and the ratios")
    a = ap.parse_args(argv)
    if a.query_cost:
        rows = query_cost()
        write_result(a.out / "query_cost.json", {"rows": rows})
        print("us per state, multilinear / simplex = ratio (best of 100 calls of about 0.2 ms each)")
        print(format_query_cost(rows))
        return
    if not a.report:
        tasks, methods = a.tasks.split(","), a.methods.split(",")
        for what, given, known in (("task", tasks, TASKS), ("method", methods, METHODS)):
            unknown = [x for x in given if x not in known]
            if unknown:
                raise SystemExit(f"unknown {what} {unknown}; known: {list(known)}")
        cells = plan_cells(a.plan, tasks, methods, [int(s) for s in a.seeds.split(",")],
                           [int(b) for b in a.budgets.split(",") if b])
        print(f"{len(cells)} cells; cvq {cvq.__version__}; discrete {has_discrete()}, simplex {has_simplex()}",
              flush=True)
        run_cells(a.out, cells, resume=not a.no_resume)
    from classic_report import report

    print(report(a.out, a.plan, a.figure))
    if a.json is not None:
        print(f"wrote {write_bench_json(a.json, 'bench/classic.py', load_results(a.out / 'runs'))}")


if __name__ == "__main__":
    main()
