"""The shooting experiment on BallShoot-v0 (``cvq reproduce --task shoot``, docs/shoot.md): the stages
that differ from the paper's task, on the same :class:`~cvq.paper.experiment.Run`.

1. :func:`collect_data`: random representative actions, each held until the next update time
   (section 3.3 on the 4-D state grid), the start difficulty scheduled by Learning from Easy
   Missions (:class:`cvq.envs.shoot_collection.BallShootCollection`, the env's recommended
   collection with the settings' values).
2. training is the paper task's (:func:`cvq.paper.experiment.train_agents`): ``cvq``, ``tabular`` and
   ``cvq_annealed`` on the same data set.
3. :func:`evaluate`: the seeded starts over the difficulty range (:mod:`cvq.paper.shoot_eval`), for
   every learner and for the collection's random policy (``random``, the baseline).
4. :func:`make_figures`: success against difficulty, paths from above, a strip of camera frames.
5. :func:`write_metrics`: ``metrics.json`` in the shape of the paper task's, ``metrics.txt``,
   ``batch_runs.json``.
"""
from __future__ import annotations

import functools

import json
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any, Dict, List

import numpy as np

from cvq.agent import Agent
from cvq.data import Dataset
from cvq.envs.shoot_collection import BallShootCollection
from cvq.paper.args import Args
from cvq.paper.metrics import replay_summary
from cvq.paper.shoot_eval import evaluate_shots, load_random, make_shoot_env, shoot_starts, summarize_shots

__all__ = ["RANDOM", "TABLE_ROWS", "collection_spec", "collection_env", "check", "collect_data", "evaluate",
           "random_source", "method_metrics", "dataset_metrics", "make_figures", "write_metrics"]

#: the baseline's name in the tables: the collection's random policy, evaluated as the learners are
RANDOM = "random"
#: the rows of the printed table
TABLE_ROWS = (("success_rate", "{:.0%}"), ("success_hard_rate", "{:.0%}"), ("out_of_field_rate", "{:.0%}"),
              ("time_to_goal_s", "{:.2f}"), ("jerk", "{:.4f}"), ("sweeps", "{:d}"))
#: BallShoot's task events counted during collection (boolean ``info`` entries)
SHOOT_FLAGS = ("ball_visible", "goal_visible")


def collection_spec(args: Args) -> BallShootCollection:
    """The env's recommended collection with the settings' actions and LEM schedule."""
    return BallShootCollection(explore=args.explore, ramp_frames=int(round(args.collect_ramp * args.collect_frames)),
                               revisit=args.collect_revisit, episode_frames=args.collect_episode_frames)


def collection_env(args: Args):
    return make_shoot_env(args.collect_camera)


def check(args: Args) -> None:
    """The shoot task's checks of ``args`` (its fields' own are :func:`cvq.paper.args.check_fields`'s):
    the collection spec and an agent built on the settings' grids."""
    from cvq.paper.experiment import make_agent

    collection_spec(args)
    env = collection_env(args)
    try:
        make_agent(env, "cvq", args)
    finally:
        env.close()


def collect_data(run) -> Dataset:
    """Stage 1: random exploration with LEM; writes ``dataset.npz``; sets ``run.data`` and ``run.setup``."""
    from cvq.paper.experiment import Setup, _log, explore

    args = run.args
    env = collection_env(args)
    spec = collection_spec(args)
    try:
        data = explore(run, env, functools.partial(collection_env, args), spec, SHOOT_FLAGS,
                       f"[1/5] collecting {args.collect_frames} frames of random exploration ({args.collect_camera} "
                       f"camera, {args.explore} actions, difficulty ramped over {spec.ramp_frames} frames) ...")
        frames = args.eval_frames if args.eval_frames is not None else env.spec.max_episode_steps
        run.setup = Setup(env.observation_space, env.action_space, None, int(frames), None,
                          float(env.unwrapped.metadata["render_fps"]))
    finally:
        env.close()
    data.meta.update({"camera": args.collect_camera})
    data.save(run.out / "dataset.npz")
    _log(f"      {len(data)} experiences, {data.meta['episodes_started']} episodes, "
         f"{int((data.r > 0).sum())} goals", run.quiet)
    if len(data) == 0:
        raise ValueError(f"collect_frames={args.collect_frames} gave no experience (no update interval "
                         f"closed): collect more frames")
    run.data = data
    return data


def random_source(args: Args, agent: Agent) -> str:
    """The random baseline as :func:`cvq.paper.shoot_eval.load_random` reads it: the agent's
    representative actions, held for the update timing's timeout."""
    return json.dumps({"actions": np.asarray(agent.action_grid.vertices).tolist(), "hold": args.timeout,
                       "seed": args.seed})


def evaluate(run) -> Dict[str, List[Dict[str, Any]]]:
    """Stage 3: the seeded starts for every learner and the random baseline; sets ``run.starts``
    and ``run.per_start`` (returned)."""
    from cvq.paper.experiment import _log, _need

    _need(run, "setup", "agents")
    args, setup = run.args, run.setup
    run.starts = shoot_starts(args.seed, args.batch_starts)
    _log(f"[3/5] {len(run.starts)} seeded starts, difficulty 0 to 1 ({args.batch_camera} camera) ...", run.quiet)
    common = dict(camera=args.batch_camera, frames=setup.eval_frames, workers=args.workers, progress=args.progress)
    run.per_start = {m: evaluate_shots(run.out / f"agent_{m}.npz", run.starts, desc=f"shots {m}", **common)
                     for m in run.agents}
    run.per_start[RANDOM] = evaluate_shots(random_source(args, run.agents["cvq"]), run.starts,
                                           load_policy=load_random, desc="shots random", **common)
    return run.per_start


def method_metrics(agent: Any, per_start: List[Dict[str, Any]]) -> Dict[str, Any]:
    """One method's entry of ``metrics.json``: the summary of its runs, and its replay (a learner's)."""
    m = summarize_shots(per_start)
    if isinstance(agent, Agent):
        m["sweeps"], m["converged"] = replay_summary(agent)
        if "anneal" in agent.history:
            a = agent.history["anneal"]
            m["anneal"] = {"sweeps": a["sweeps"], "alpha_first": a["alpha"][0], "alpha_last": a["alpha"][-1],
                           "changed": int(sum(a["changed"]))}
    return m


def dataset_metrics(data: Dataset) -> Dict[str, Any]:
    """The data set's entry of ``metrics.json``."""
    meta = data.meta
    return {"size": len(data), "frames": meta["frames"], "episodes": meta["episodes_started"],
            "episodes_terminated": meta["episodes_terminated"], "episodes_truncated": meta["episodes_truncated"],
            "experiences_rewarded": int((data.r > 0).sum()), "ramp_frames": meta["collection"]["ramp_frames"],
            "fire_reasons": meta["fire_reasons"], "path": "dataset.npz"}


def make_figures(run) -> Dict[str, Path]:
    """Stage 4: the three figures as PNG files in ``run.out``; adds them to ``run.figures``."""
    from cvq.paper import shoot_plots
    from cvq.paper.experiment import _log, _need

    _need(run, "setup", "agents", "per_start")
    _log("[4/5] figures ...", run.quiet)
    run.figures.update(shoot_plots.shoot_figures(run.args, run.agents, run.per_start, run.starts, run.setup,
                                                 run.out))
    return run.figures


def write_metrics(run) -> Dict[str, Any]:
    """Stage 5: ``metrics.json``, ``batch_runs.json`` and ``metrics.txt``; sets ``run.metrics``."""
    from cvq.paper.experiment import _need, save_metrics

    _need(run, "data", "setup", "agents", "per_start")
    args, setup = run.args, run.setup
    metrics: Dict[str, Any] = {m: method_metrics(run.agents.get(m), run.per_start[m]) for m in run.per_start}
    metrics["dataset"] = dataset_metrics(run.data)
    metrics["config"] = asdict(replace(args, eval_frames=setup.eval_frames))
    return save_metrics(run, metrics, TABLE_ROWS)
