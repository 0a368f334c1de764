"""The shoot task of ``bench/peers.py`` (``--task shoot``): SB3's SAC on ``cvq/BallShoot-v0`` at the
frames of ``cvq reproduce --task shoot``, evaluated by the pipeline's own protocol.

* Training env: ``cvq/BallShoot-v0`` (analytic camera) with the pipeline's Learning from Easy
  Missions schedule (``cvq.envs.shoot_collection.EasyMissions``, the settings of
  ``Args(task="shoot")``: the difficulty ramped over ``collect_ramp`` of the budget, the same
  revisit share and episode cut), so that SAC meets the same curriculum as the random
  exploration that cvq's data set comes from.
* Evaluation: the 50 seeded starts of the run's seed over difficulties 0 to 1
  (``cvq.paper.shoot_eval.shoot_starts``, ``run_shot``, ``summarize_shots``), the same as the
  pipeline's, so a SAC record compares with that seed's ``metrics.json``.

The cvq learners of this task are the pipeline's (``cvq reproduce --task shoot``), not re-run here.
"""
from __future__ import annotations

from typing import Any, Dict

import gymnasium as gym

from cvq.envs import SHOOT_ENV_ID
from cvq.envs.shoot_collection import EasyMissions
from cvq.paper.args import Args
from cvq.paper.shoot_eval import run_shot, shoot_starts, shot_stats, summarize_shots

BALLSHOOT = SHOOT_ENV_ID
#: the budget: the pipeline's collection frames
SHOOT_FRAMES = Args(task="shoot").collect_frames
#: the metrics of a record, and the table's columns
SHOOT_METRICS = ("starts", "success_rate", "success_hard_rate", "out_of_field_rate", "time_to_goal_s", "jerk")
SHOOT_COLUMNS = (("success_rate", "{:.0%}"), ("success_hard_rate", "{:.0%}"), ("out_of_field_rate", "{:.0%}"),
                 ("jerk", "{:.4f}"))


def ballshoot_train_env(seed: int = 0) -> gym.Env:
    """BallShoot-v0 (analytic camera) under the pipeline's LEM schedule over SHOOT_FRAMES."""
    a = Args(task="shoot")
    env = gym.make(BALLSHOOT, camera="analytic")
    return EasyMissions(env, ramp_frames=int(round(a.collect_ramp * SHOOT_FRAMES)), revisit=a.collect_revisit,
                        seed=seed, episode_frames=a.collect_episode_frames)


def eval_ballshoot(actor: Any, seed: int) -> Dict[str, Any]:
    """The pipeline's 50-start protocol on ``actor`` (anything with ``act(obs)``)."""
    env = gym.make(BALLSHOOT, camera="analytic")
    try:
        frames = int(env.spec.max_episode_steps)
        fps = float(env.unwrapped.metadata["render_fps"])
        stats = [shot_stats(run_shot(env, actor, seed=s["seed"], difficulty=s["difficulty"], frames=frames), fps)
                 for s in shoot_starts(seed, 50)]
    finally:
        env.close()
    m = summarize_shots(stats)
    return {k: m[k] for k in SHOOT_METRICS}
