"""The evaluation protocol of ``cvq reproduce --task shoot`` on BallShoot-v0 (fixed before any
result was seen; docs/shoot.md).

Per seed, ``count`` (default 50) starts, start k at difficulty ``k / (count - 1)`` (evenly over
[0, 1], both ends included), its reset seeded ``seed * 100_003 + 20_000 + k``. Each run acts
greedily on every frame from the start until the env ends the episode (goal scored, ball out of
the field) or its time limit (600 frames = 20 s). Metrics per method:

``success_rate``
    fraction of starts that score (the ball's centre over the goal line between the posts).
``success_by_difficulty``
    the success rate per bin of :data:`DIFFICULTY_BINS` (five bins of width 0.2; 10 starts each
    of 50; the last bin [0.8, 1] holds the hardest starts, ``success_hard_rate``).
``time_to_goal_s``
    mean time of the scoring frame over the successful starts (s; None if none).
``out_of_field_rate``
    fraction of starts in which the ball leaves the field (not through the goal).
``jerk``
    mean over starts of the mean over frames of the squared frame-to-frame change of the motor
    command, averaged over the two wheels (as BallChase's).

A policy is anything with ``act(obs) -> action`` (a :class:`cvq.Agent`, :class:`HeldRandom`, or
an adapter around another library's model).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from cvq.envs import SHOOT_ENV_ID
from cvq.envs.shoot_task import GOAL_SCORED, OUT_OF_FIELD
from cvq.paper.evaluation import evaluate_batch, jerk

__all__ = ["DIFFICULTY_BINS", "make_shoot_env", "shoot_starts", "run_shot", "shot_stats", "summarize_shots",
           "evaluate_shots", "HeldRandom", "load_random"]

#: the bins of ``success_by_difficulty``: [0, 0.2), [0.2, 0.4), ..., [0.8, 1.0]
DIFFICULTY_BINS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)


def make_shoot_env(camera: str = "analytic", render_mode=None, **kw):
    """``gymnasium.make("cvq/BallShoot-v0", camera=..., ...)``."""
    import gymnasium

    from cvq.envs import register_envs

    register_envs()
    if render_mode is not None:
        kw["render_mode"] = render_mode
    return gymnasium.make(SHOOT_ENV_ID, camera=camera, **kw)


def shoot_starts(seed: int, count: int) -> List[Dict[str, Any]]:
    """``count`` seeded starts, difficulties evenly over [0, 1]."""
    levels = np.linspace(0.0, 1.0, count) if count > 1 else np.array([0.0])
    return [{"seed": int(seed * 100_003 + 20_000 + k), "difficulty": float(levels[k])} for k in range(count)]


def run_shot(env, policy, *, seed: int, difficulty: float, frames: int,
             capture: Sequence[int] = ()) -> Dict[str, Any]:
    """One greedy run from the start at ``difficulty`` (reset seeded ``seed``), at most ``frames``
    frames; ``capture`` lists frames whose camera image is returned (0: the start)."""
    base = env.unwrapped
    obs, info = base.reset(seed=seed, options={"difficulty": difficulty})
    poses, balls, acts = [info["robot_pose"]], [info["ball_world"]], []
    images: Dict[int, np.ndarray] = {}
    wanted = set(int(c) for c in capture)
    if 0 in wanted:
        images[0] = np.asarray(base.camera_image())
    end, t = None, 0
    for t in range(1, frames + 1):
        action = np.asarray(policy.act(obs), dtype=np.float64).reshape(-1)
        obs, _, terminated, _, info = base.step(action.astype(np.float32))
        acts.append(action)
        poses.append(info["robot_pose"])
        balls.append(info["ball_world"])
        if t in wanted:
            images[t] = np.asarray(base.camera_image())
        if terminated:
            end = info["end"]
            break
    return {"seed": seed, "difficulty": difficulty, "end": end, "frames": t,
            "action": np.array(acts) if acts else np.zeros((0, 2)), "robot_pose": np.array(poses),
            "ball_world": np.array(balls), "images": images}


def shot_stats(res: Dict[str, Any], fps: float) -> Dict[str, Any]:
    """Per-run statistics used by :func:`summarize_shots`."""
    scored = res["end"] == GOAL_SCORED
    return {"seed": res["seed"], "difficulty": res["difficulty"], "success": bool(scored),
            "time_to_goal_s": res["frames"] / fps if scored else None,
            "out_of_field": res["end"] == OUT_OF_FIELD, "jerk": jerk(res["action"]),
            "frames": int(len(res["action"]))}


def _bin_label(lo: float, hi: float) -> str:
    return f"{lo:.1f}-{hi:.1f}"


def summarize_shots(stats: List[Dict[str, Any]]) -> Dict[str, Any]:
    """Aggregate per-run statistics into the metrics of one method."""
    n = len(stats)
    ttg = [s["time_to_goal_s"] for s in stats if s["time_to_goal_s"] is not None]
    by_bin: Dict[str, Optional[float]] = {}
    edges = DIFFICULTY_BINS
    for i, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
        last = i == len(edges) - 2
        inside = [s["success"] for s in stats if lo <= s["difficulty"] < hi or (last and s["difficulty"] == hi)]
        by_bin[_bin_label(lo, hi)] = sum(inside) / len(inside) if inside else None
    return {"starts": n, "success_rate": sum(s["success"] for s in stats) / n,
            "success_by_difficulty": by_bin, "success_hard_rate": by_bin[_bin_label(*edges[-2:])],
            "time_to_goal_s": float(np.mean(ttg)) if ttg else None,
            "out_of_field_rate": sum(s["out_of_field"] for s in stats) / n,
            "jerk": float(np.mean([s["jerk"] for s in stats]))}


class HeldRandom:
    """The random policy of the collection: a representative action drawn uniformly, held for
    ``hold`` frames (the update timing's timeout), then another; seeded."""

    def __init__(self, actions: np.ndarray, hold: int, seed: int):
        self.actions = np.asarray(actions, dtype=np.float64)
        self.hold = int(hold)
        self._rng = np.random.default_rng((int(seed), 31))
        self._left, self._action = 0, self.actions[0]

    def act(self, obs: Any) -> np.ndarray:
        if self._left == 0:
            self._action = self.actions[self._rng.integers(len(self.actions))]
            self._left = self.hold
        self._left -= 1
        return self._action


def load_random(source: str) -> HeldRandom:
    """A :class:`HeldRandom` from the JSON ``{"actions": ..., "hold": ..., "seed": ...}``."""
    spec = json.loads(source)
    return HeldRandom(np.asarray(spec["actions"]), spec["hold"], spec["seed"])


def _shot_worker(job) -> List[Dict[str, Any]]:
    load_policy, source, starts, camera, _, frames = job
    policy = load_policy(source)
    env = make_shoot_env(camera)
    fps = float(env.unwrapped.metadata["render_fps"])
    try:
        return [shot_stats(run_shot(env, policy, seed=s["seed"], difficulty=s["difficulty"], frames=frames), fps)
                for s in starts]
    finally:
        env.close()


def evaluate_shots(source: Any, starts: List[Dict[str, Any]], *, camera: str, frames: int, workers: int = 1,
                   progress: bool = True, desc: str = "shots", load_policy=None) -> List[Dict[str, Any]]:
    """Every start with the policy at ``source`` (a saved agent's path, read by ``cvq.Agent.load``,
    or what ``load_policy`` reads), in the order of ``starts`` whatever ``workers`` is."""
    kw = {} if load_policy is None else {"load_policy": load_policy}
    return evaluate_batch(Path(source) if load_policy is None else source, starts, camera=camera,
                          goal_tolerance=None, frames=frames, workers=workers, progress=progress, desc=desc,
                          worker=_shot_worker, **kw)
