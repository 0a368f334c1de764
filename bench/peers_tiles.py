"""Tile coding on the paper's task: ``tiles`` of ``bench/peers.py`` on ``cvq/BallChase-v0``.

The paper sets its method against CMAC (tile coding), which "generally need a lot of learning
data". This runs the classic suite's tile coder (``classic_peers.tiles_agent``: mushroom-rl's
``TrueOnlineSARSALambda`` on ``Tiles``, the same settings, :data:`classic_peers.TILES`) online
on BallChase with the analytic camera, in the env the pipeline's collection explores
(``cvq.paper.experiment.collection_env`` through ``collection_spec(args).exploring``: ball
0.35-3 m away, the goal pays 1 and the episode goes on, a share of the episodes starting at the
goal), for the pipeline's frame budget (``Args().collect_frames``) with checkpoints at a quarter
of it and below. The tiles cover the observation box (the image, 256 x 220 px: 10 per axis);
the actions are 5 torques per wheel, their 25 combinations (cvq's representative actions).

Each checkpoint is evaluated by the pipeline's own batch (``cvq.paper.evaluation.evaluate_batch``
on ``batch_starts`` of the run's seed, the env's time limit per run, ``summarize``): through the
analytic camera (``metrics``, as the other rows of ``bench/peers.py``) and through the rendered
camera (``metrics_render``, the camera of ``docs/metrics.json``'s rows).
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Dict, List, Sequence

import numpy as np

from cvq.paper.evaluation import evaluate_batch, summarize
from cvq.paper.experiment import Args, batch_starts, collection_env, collection_spec, widest_bearing

from _common import Clock, Curve, TimedEnv, write_result

#: the policies :func:`evaluate_batch` reads, by name (it runs in this process: ``workers=1``)
_POLICIES: Dict[str, Any] = {}


def _policy(name: str) -> Any:
    return _POLICIES[name]


def evaluate(policy: Any, seed: int, camera: str) -> Dict[str, Any]:
    """The pipeline's 50-start batch of seed ``seed`` through ``camera`` for ``policy`` (``act(obs)``)."""
    args = Args(seed=seed)
    env = collection_env(args)
    try:
        starts = batch_starts(args, widest_bearing(env, args.step_distance))
        frames = int(args.eval_frames or env.spec.max_episode_steps)
    finally:
        env.close()
    _POLICIES["tiles"] = policy
    stats = evaluate_batch(Path("tiles"), starts, camera=camera, goal_tolerance=args.goal_tolerance, frames=frames,
                           workers=1, progress=False, load_policy=_policy)
    m = summarize(stats)
    return {k: v for k, v in m.items() if k != "final_centroid_px"}


def run(out: Path, task: str, method: str, seed: int, checkpoints: Sequence[int], result_path, base_record) -> None:
    """One online run of the tile coder to ``max(checkpoints)`` frames; each checkpoint's record
    is written as it is evaluated (``result_path(out, task, method, seed, frames)``)."""
    from classic_peers import TilesPolicy, _action_values, tiles_agent, tiles_learn

    args = Args(seed=seed)
    np.random.seed(seed)  # mushroom-rl draws its tiling offsets and exploration from numpy's global generator
    clock = Clock()
    raw = collection_env(args)
    low = np.asarray(raw.observation_space.low, dtype=np.float64)
    high = np.asarray(raw.observation_space.high, dtype=np.float64)
    values = _action_values(raw)
    agent, settings = tiles_agent(low, high, len(values))
    settings.update(actions=np.asarray(values).tolist(), env="the pipeline's collection env (collection_spec)",
                    collect_camera=args.collect_camera)
    policy = TilesPolicy(agent, values, discrete=False)
    curve = Curve(clock, checkpoints)
    both: List[Dict[str, Any]] = []

    def evaluate_both() -> Dict[str, Any]:
        t0 = time.perf_counter()
        m = evaluate(policy, seed, "analytic")
        both.append({"metrics_render": evaluate(policy, seed, "render"), "eval_s": time.perf_counter() - t0})
        return {**m, "mean_return": float("nan")}  # the curve's return: BallChase's metrics are the batch's

    def at_checkpoint(frames: int, metrics: Dict[str, Any]) -> None:
        rec = base_record(task, method, seed, frames)
        metrics = {k: v for k, v in metrics.items() if k != "mean_return"}
        rec.update({"experience_s": clock.env_s, "learning_s": curve.learning_s(),
                    "learning_cpu_s": curve.learning_cpu_s(), "env_cpu_s": clock.env_cpu_s, "frames_learned": frames,
                    "metrics": metrics, **both[-1], "settings": settings,
                    "curve_success_rate": [[p[0], curve.metrics[p[0]]["success_rate"]] for p in curve.points],
                    "curve_learning_cpu_s": curve.cpu})
        write_result(result_path(out, task, method, seed, frames), rec)

    with collection_spec(args).exploring(raw, seed) as explored:
        env = TimedEnv(explored, clock)
        tiles_learn(env, policy, max(checkpoints), seed, curve, evaluate_both, at_checkpoint)
    raw.close()
