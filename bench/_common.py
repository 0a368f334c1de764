"""Pieces shared by the benches beside other libraries (``peers.py``, ``classic.py``).

* :class:`Clock` and :class:`TimedEnv`: the time spent inside an env's ``step``/``reset``, one
  wrapper for every method, so "experience" and "learning" wall time split the same way.
* :func:`eval_episodes`: greedy episodes on fixed seeds through SB3's ``predict`` protocol.
* :data:`CURVE_FRAMES` and :class:`Curve`: the learning-curve protocol of the online methods
  (the bench's evaluation at fixed frames, the learning CPU time without the env's).
* :func:`write_result`: one JSON record per evaluated cell, written atomically, with the
  machine's load and the versions of the libraries involved.
* :func:`cell` and :func:`load_results`: the report's number formatting and its input.
* :func:`write_bench_json`: every record in one file with its provenance (``--json PATH``),
  the input of ``python -m cvq.paper.results``.
"""
from __future__ import annotations

import datetime as _dt
import importlib
import json
import os
import platform
import shlex
import socket
import sys
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Union

import gymnasium as gym
import numpy as np

import cvq
from cvq.persist import write_atomic

#: the evaluation episodes of every gymnasium task: 20 greedy episodes on these reset seeds
EVAL_EPISODE_SEEDS = tuple(range(10_000, 10_020))
#: the learning curve's checkpoints (frames): every online method is evaluated there (at most its budget)
CURVE_FRAMES = (5_000, 10_000, 25_000, 50_000, 75_000, 100_000)
#: libraries whose version a record keeps when they are importable
OPTIONAL_LIBRARIES = ("stable_baselines3", "torch", "d3rlpy", "mushroom_rl")


class Clock:
    """Seconds spent inside env.step/env.reset (shared by all the envs of one run): wall time
    (``env_s``) and this process's CPU time (``env_cpu_s``)."""

    def __init__(self) -> None:
        self.env_s = 0.0
        self.env_cpu_s = 0.0
        self.frames = 0


class TimedEnv(gym.Wrapper):
    """Adds the time of every ``step`` and ``reset`` to a :class:`Clock`."""

    def __init__(self, env: gym.Env, clock: Clock) -> None:
        super().__init__(env)
        self.clock = clock

    def step(self, action):
        t, c = time.perf_counter(), time.process_time()
        out = self.env.step(action)
        self.clock.env_s += time.perf_counter() - t
        self.clock.env_cpu_s += time.process_time() - c
        self.clock.frames += 1
        return out

    def reset(self, **kw):
        t, c = time.perf_counter(), time.process_time()
        out = self.env.reset(**kw)
        self.clock.env_s += time.perf_counter() - t
        self.clock.env_cpu_s += time.process_time() - c
        return out


class Curve:
    """The learning curve of one online run: at each checkpoint, ``evaluate()`` (whose wall and
    CPU time are kept out of the learning time) gives the metrics; ``points`` is
    ``[[frames, mean_return], ...]`` and ``cpu`` the learning CPU time at each checkpoint
    (the process's CPU time since the start, without the env's (``clock.env_cpu_s``) nor the
    evaluations')."""

    def __init__(self, clock: Clock, checkpoints: Sequence[int]) -> None:
        self.clock, self.todo = clock, sorted(checkpoints)
        self.points: List[List[float]] = []
        self.cpu: List[List[float]] = []
        self.metrics: Dict[int, Dict[str, Any]] = {}
        self.eval_s = self.eval_cpu_s = 0.0
        self.t0, self.c0 = time.perf_counter(), time.process_time()

    def due(self, frames: int) -> bool:
        return bool(self.todo) and frames >= self.todo[0]

    def learning_s(self) -> float:
        return time.perf_counter() - self.t0 - self.eval_s - self.clock.env_s

    def learning_cpu_s(self) -> float:
        return time.process_time() - self.c0 - self.eval_cpu_s - self.clock.env_cpu_s

    def record(self, frames: int, evaluate: Callable[[], Dict[str, Any]]) -> Dict[str, Any]:
        """Evaluate at the checkpoint ``frames`` (the next one due) and note the point."""
        self.todo.pop(0)
        cpu = self.learning_cpu_s()
        t, c = time.perf_counter(), time.process_time()
        m = evaluate()
        self.eval_s += time.perf_counter() - t
        self.eval_cpu_s += time.process_time() - c
        self.points.append([int(frames), float(m["mean_return"])])
        self.cpu.append([int(frames), float(cpu)])
        self.metrics[int(frames)] = m
        return m

    def upto(self, frames: int) -> Dict[str, Any]:
        """The curve's fields of a record at ``frames``: the points up to it."""
        return {"curve": [p for p in self.points if p[0] <= frames],
                "curve_learning_cpu_s": [p for p in self.cpu if p[0] <= frames]}


def eval_episodes(env: Union[str, Callable[[], gym.Env]], predictor,
                  seeds: Sequence[int] = EVAL_EPISODE_SEEDS) -> Dict[str, Any]:
    """Greedy episodes (``predictor.predict(obs, deterministic=True)``) on the reset ``seeds``:
    mean and std of the return, and the share of episodes that terminated (for MountainCar
    the goal; for CartPole and Acrobot a fall or the goal: read it per task). ``env`` is a
    gymnasium id or a function making the env (e.g. with an observation wrapper). A predictor
    with memory across frames (e.g. one holding its action) may define ``episode_start()``,
    called before each episode."""
    e = gym.make(env) if isinstance(env, str) else env()
    returns, terminated = [], []
    try:
        for s in seeds:
            obs, _ = e.reset(seed=s)
            if hasattr(predictor, "episode_start"):
                predictor.episode_start()
            total, done, term = 0.0, False, False
            while not done:
                obs, r, term, trunc, _ = e.step(predictor.predict(obs, deterministic=True)[0])
                total += float(r)
                done = term or trunc
            returns.append(total)
            terminated.append(bool(term))
    finally:
        e.close()
    return {"episodes": len(returns), "mean_return": float(np.mean(returns)),
            "std_return": float(np.std(returns)), "success_rate": float(np.mean(terminated)),
            "returns": [float(x) for x in returns]}


def versions() -> Dict[str, str]:
    """cvq, gymnasium, numpy, Python and whichever of :data:`OPTIONAL_LIBRARIES` import."""
    v = {"cvq": cvq.__version__, "gymnasium": gym.__version__, "numpy": np.__version__,
         "python": platform.python_version()}
    for name in OPTIONAL_LIBRARIES:
        try:
            v[name] = str(importlib.import_module(name).__version__)
        except ImportError:
            pass
    return v


def write_result(path: Path, record: Dict[str, Any]) -> None:
    """Atomic: a reader never sees half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    record = {**record, "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
              "host": socket.gethostname(), "cpus": os.cpu_count(), "loadavg_end": list(os.getloadavg()),
              "versions": versions()}
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(record, indent=1))
    os.replace(tmp, path)


def write_bench_json(path: Path, bench: str, records: List[Dict[str, Any]]) -> Path:
    """``records`` (every cell's JSON) in one file, with the command line that ran ``bench``
    and its provenance (commit, versions, machine: :func:`cvq.paper.provenance.provenance`)."""
    from cvq.paper.provenance import provenance

    command = shlex.join(["python", bench, *sys.argv[1:]])
    write_atomic(Path(path), (json.dumps({"format": "cvq-bench", "bench": bench, "provenance": provenance(command),
                                          "records": records}, indent=1) + "\n").encode())
    return Path(path)


def load_results(folder: Path) -> List[Dict[str, Any]]:
    """Every ``*.json`` record directly under ``folder``, in file-name order."""
    return [json.loads(p.read_text()) for p in sorted(folder.glob("*.json"))]


def cell(values: Sequence[Optional[float]], fmt: str) -> str:
    """``mean ± std`` of the values that exist (one value alone, ``n/a`` for none)."""
    v = [x for x in values if x is not None]
    if not v:
        return "n/a"
    if len(v) == 1:
        return fmt.format(v[0])
    return f"{fmt.format(float(np.mean(v)))} ± {fmt.format(float(np.std(v))).lstrip('-')}"


def sb3_checkpoints(checkpoints: Sequence[int], on_checkpoint: Callable[..., float]):
    """An SB3 callback that calls ``on_checkpoint(model, frames, elapsed_s, frames_learned)``
    when the run passes each of ``checkpoints`` (frames, over all sub-envs) and stops after
    the last. ``elapsed_s`` is the training wall time so far without the
    evaluations (``on_checkpoint`` returns the seconds its evaluation took);
    ``frames_learned`` counts the frames collected before the policy's last update (for PPO
    the completed rollouts)."""
    from stable_baselines3.common.callbacks import BaseCallback

    todo = sorted(checkpoints)

    class Checkpoints(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.t_start = time.perf_counter()
            self.eval_s = 0.0
            self.learned = 0

        def _on_rollout_end(self) -> None:
            self.learned = self.num_timesteps

        def _on_step(self) -> bool:
            if self.num_timesteps < todo[0]:
                return True
            frames = todo.pop(0)
            elapsed = time.perf_counter() - self.t_start - self.eval_s
            self.eval_s += float(on_checkpoint(self.model, frames, elapsed, self.learned))
            return bool(todo)

    return Checkpoints()
