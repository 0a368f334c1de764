"""The evaluation protocol of the reproduction on BallChase-v0: step-response runs and their
statistics (fixed before looking at results).

Each evaluation run lasts ``frames`` frames (the experiment's default: the env's registered
time limit, 400 frames = 13.3 s; the paper's figure 7 spans 250), acting greedily on every
frame. Reaching the goal does not stop the run (a step response shows settling: overshoot and
oscillation around the goal count); losing the ball does. Metrics per method:

``success_rate``
    fraction of starts that reach the goal (the env's goal test) before losing the ball, within
    the run (what an env episode would count as success).
``time_to_goal_s``
    mean time of the first goal frame over the successful starts (s; None if none).
``final_error_px``
    mean over starts that still see the ball at the end of the run of the mean distance
    (px) of the centroid from the image centre (128, 110) over the run's last second.
``jerk``
    mean over starts of the mean over frames of the squared change of the motor command from
    one frame to the next, averaged over the two wheels (torque fraction^2 per frame^2).
``ball_lost_rate``
    fraction of starts that lose the ball at any time during the run.
``settling_rate``
    fraction of starts that reach the goal and *settle*: from the first goal frame to the end of
    the run the centroid stays within the env's goal tolerance of the image centre, the ball
    never lost (a run that reaches the goal and drifts off or oscillates out does not settle).

A policy is anything with ``act(obs) -> action`` (a :class:`cvq.Agent`, or an adapter around
another library's model).
"""
from __future__ import annotations

import multiprocessing as mp
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from cvq.envs import ENV_ID, GOAL
from cvq.rollout import SingleEnvLoop, rollout

__all__ = ["make_env", "goal_tolerance_of", "fps_of", "widest_bearing", "start_list", "run_policy",
           "run_stats", "summarize", "jerk", "evaluate_batch", "evaluate_batches"]

_GOAL = np.asarray(GOAL)


def make_env(camera: str = "analytic", goal_tolerance: Optional[float] = None, render_mode=None, **kw):
    """``gymnasium.make("cvq/BallChase-v0", camera=..., ...)``; None keeps the env's default."""
    import gymnasium

    from cvq.envs import register_envs

    register_envs()  # a no-op once registered (importing cvq also does it)
    kw["camera"] = camera
    if goal_tolerance is not None:
        kw["goal_tolerance"] = goal_tolerance
    if render_mode is not None:
        kw["render_mode"] = render_mode
    return gymnasium.make(ENV_ID, **kw)


def goal_tolerance_of(env) -> float:
    return float(getattr(env.unwrapped, "goal_tolerance"))


def fps_of(env) -> float:
    """The env's frames per second (``metadata["render_fps"]``), the one source of every time in s."""
    return float(env.unwrapped.metadata["render_fps"])


def widest_bearing(env, distance: float) -> float:
    """Largest bearing (degrees) at which a ball ``distance`` m away is still (at least partly)
    in view: the env's own answer (``BallChaseEnv.widest_bearing``, which also bounds the
    bearings its reset accepts)."""
    return float(env.unwrapped.widest_bearing(distance))


def start_list(seed: int, count: int, distance: float, max_bearing: float) -> List[Dict[str, Any]]:
    """``count`` seeded starts ``distance`` m away, bearings evenly spread over +-max_bearing."""
    bearings = np.linspace(-max_bearing, max_bearing, count) if count > 1 else np.array([0.0])
    return [{"seed": int(seed * 100_003 + 10_000 + k), "ball_distance": float(distance),
             "ball_bearing": float(bearings[k])} for k in range(count)]


def jerk(actions: np.ndarray) -> float:
    """Mean over frames and wheels of the squared frame-to-frame change of the command."""
    u = np.asarray(actions, dtype=np.float64)
    return float(np.mean(np.diff(u, axis=0) ** 2)) if len(u) >= 2 else 0.0


def run_policy(env, agent, *, seed: int, distance: float, bearing: float, frames: int,
               goal_tolerance: float, push: Optional[Tuple[int, Sequence[float]]] = None,
               capture: Sequence[int] = (), third_person: bool = False) -> Dict[str, Any]:
    """One greedy evaluation run of ``frames`` frames (acting on every frame).

    Steps the unwrapped env directly so that reaching the goal does not end the run (the
    step response continues past it); the run ends early only when the ball is lost.
    ``push=(frame, velocity_xy)`` pushes the ball at that frame; ``capture`` lists frames whose
    camera image (and third-person view) are returned.
    """
    base = env.unwrapped
    obs, info = base.reset(seed=seed, options={"ball_distance": distance, "ball_bearing": bearing})
    cents = [np.asarray(obs, dtype=np.float64)]
    acts: List[np.ndarray] = []
    poses: List[np.ndarray] = []
    balls: List[np.ndarray] = []

    def track(inf) -> None:
        if "robot_pose" in inf and "ball_world" in inf:
            poses.append(np.asarray(inf["robot_pose"], dtype=np.float64))
            balls.append(np.asarray(inf["ball_world"], dtype=np.float64)[:2])

    track(info)
    first_goal: Optional[int] = None
    lost_at: Optional[int] = None
    images: Dict[int, Dict[str, np.ndarray]] = {}
    wanted = set(int(c) for c in capture)

    def grab(t: int) -> None:
        shot = {"camera": np.asarray(base.camera_image())}
        if third_person:
            shot["third"] = np.asarray(base.render())
        images[t] = shot

    if 0 in wanted:
        grab(0)
    loop = SingleEnvLoop(base, autoreset=False)  # the run goes on past the goal
    steps = rollout(loop, np.asarray(obs, dtype=np.float64).reshape(1, -1),
                    lambda rows: np.asarray(agent.act(rows[0]))[None])
    for t in range(1, frames + 1):
        if push is not None and t == push[0]:
            base.push_ball(np.asarray(push[1], dtype=np.float64))
        step = next(steps)  # acts on the last observation, then steps the env
        acts.append(np.asarray(step.actions[0], dtype=np.float64))
        info = step.infos[0]
        track(info)
        if info.get("ball_lost", False):
            lost_at = t
            break
        cents.append(step.final_obs[0])
        err = float(np.hypot(*(cents[-1] - _GOAL)))
        if first_goal is None and (info.get("goal_reached", False) or err <= goal_tolerance):
            first_goal = t
        if t in wanted:
            grab(t)
    c = np.array(cents)
    u = np.array(acts) if acts else np.zeros((0, 2))
    return {"centroid": c, "action": u, "first_goal": first_goal, "lost_at": lost_at,
            "error": np.hypot(c[:, 0] - _GOAL[0], c[:, 1] - _GOAL[1]), "images": images,
            "robot_pose": np.array(poses) if poses else None, "ball_world": np.array(balls) if balls else None,
            "seed": seed, "distance": distance, "bearing": bearing, "goal_tolerance": float(goal_tolerance)}


def run_stats(res: Dict[str, Any], fps: float) -> Dict[str, Any]:
    """Per-run statistics used by :func:`summarize`."""
    lost = res["lost_at"] is not None
    success = res["first_goal"] is not None and (not lost or res["first_goal"] < res["lost_at"])
    err = res["error"]
    tail = err[-int(fps):] if not lost else None
    rest = res["centroid"][-int(fps):].mean(axis=0).tolist() if not lost else None
    # settled: within the tolerance on every frame from the first goal frame on (error[t] is frame t)
    settled = success and not lost and bool(np.all(err[res["first_goal"]:] <= res["goal_tolerance"]))
    return {"seed": res["seed"], "bearing": res["bearing"], "success": bool(success),
            "final_centroid_px": rest,
            "time_to_goal_s": (res["first_goal"] / fps) if success else None,
            "settled": bool(settled), "ball_lost": bool(lost), "lost_at_s": (res["lost_at"] / fps) if lost else None,
            "final_error_px": float(np.mean(tail)) if tail is not None else None,
            "jerk": jerk(res["action"]), "frames": int(len(res["action"]))}


def summarize(stats: List[Dict[str, Any]]) -> Dict[str, Any]:
    """Aggregate per-run statistics into the metrics of one method."""
    n = len(stats)
    ttg = [s["time_to_goal_s"] for s in stats if s["time_to_goal_s"] is not None]
    fe = [s["final_error_px"] for s in stats if s["final_error_px"] is not None]
    return {
        "starts": n,
        "success_rate": sum(s["success"] for s in stats) / n,
        "time_to_goal_s": float(np.mean(ttg)) if ttg else None,
        "final_error_px": float(np.mean(fe)) if fe else None,
        "final_error_px_median": float(np.median(fe)) if fe else None,
        "final_error_runs": len(fe),
        "final_centroid_px": (np.mean([s["final_centroid_px"] for s in stats if s["final_centroid_px"] is not None],
                                      axis=0).round(2).tolist() if fe else None),
        "jerk": float(np.mean([s["jerk"] for s in stats])),
        "ball_lost_rate": sum(s["ball_lost"] for s in stats) / n,
        "settling_rate": sum(s["settled"] for s in stats) / n,
    }


#: a process's BallChase envs of the batch, by (camera, goal tolerance): each run starts from the
#: env's settled snapshot (``reset`` restores it), so a reused env gives every start's numbers as a
#: fresh one does, without rebuilding the scene for every chunk
_ENVS: Dict[Tuple[str, Optional[float]], Any] = {}


def _batch_env(camera: str, goal_tol: Optional[float]):
    key = (camera, goal_tol)
    if key not in _ENVS:
        _ENVS[key] = make_env(camera, goal_tol)
    return _ENVS[key]


def _close_batch_envs() -> None:
    while _ENVS:
        _ENVS.popitem()[1].close()


def _batch_worker(job) -> List[Dict[str, Any]]:
    load_policy, source, starts, camera, goal_tol, frames = job
    agent = load_policy(source)
    env = _batch_env(camera, goal_tol)
    tol, fps = goal_tolerance_of(env), fps_of(env)
    return [run_stats(run_policy(env, agent, seed=s["seed"], distance=s["ball_distance"], bearing=s["ball_bearing"],
                                 frames=frames, goal_tolerance=tol), fps) for s in starts]


def _load_agent(path: str):
    from cvq.agent import Agent

    return Agent.load(path)


def evaluate_batch(agent_path: Path, starts: List[Dict[str, Any]], *, camera: str,
                   goal_tolerance: Optional[float], frames: int, workers: int = 1,
                   progress: bool = True, desc: str = "batch",
                   load_policy: Callable[[str], Any] = _load_agent,
                   worker: Callable[[Any], List[Dict[str, Any]]] = _batch_worker,
                   chunk: int = 5) -> List[Dict[str, Any]]:
    """Run every start with the saved policy at ``agent_path`` (read by ``load_policy``, a
    picklable function; default ``cvq.Agent.load``); the result order is that of ``starts``
    whatever ``workers`` is (each start is seeded on its own, so the numbers do not depend on
    it). ``worker`` runs one chunk of starts, ``(load_policy, source, starts, camera,
    goal_tolerance, frames) -> stats`` (a picklable function; default: BallChase's runs), ``chunk``
    starts at a time. :func:`evaluate_batches` runs several policies' starts in one pool."""
    return evaluate_batches({desc: agent_path}, starts, camera=camera, goal_tolerance=goal_tolerance, frames=frames,
                            workers=workers, progress=progress, desc=desc, load_policy=load_policy,
                            worker=worker, chunk=chunk)[desc]


def evaluate_batches(agent_paths: Dict[str, Any], starts: List[Dict[str, Any]], *, camera: str,
                     goal_tolerance: Optional[float], frames: int, workers: int = 1,
                     progress: bool = True, desc: str = "batch",
                     load_policy: Callable[[str], Any] = _load_agent,
                     worker: Callable[[Any], List[Dict[str, Any]]] = _batch_worker,
                     chunk: int = 5) -> Dict[str, List[Dict[str, Any]]]:
    """:func:`evaluate_batch` of every policy in ``agent_paths`` (name -> saved policy) on the
    same ``starts``, in one pool of up to ``workers`` processes (started once, each keeping its
    env from chunk to chunk); returns name -> the per-start results in the order of ``starts``,
    the numbers each policy's own :func:`evaluate_batch` gives."""
    jobs = [(load_policy, str(path), starts[i:i + chunk], camera, goal_tolerance, frames)
            for path in agent_paths.values() for i in range(0, len(starts), chunk)]
    bar = None
    if progress:
        from tqdm.auto import tqdm  # type: ignore[import-untyped]
        bar = tqdm(total=len(starts) * len(agent_paths), desc=desc, unit="start", leave=False)
    results: List[Dict[str, Any]] = []
    try:
        if workers > 1 and len(jobs) > 1:
            ctx = mp.get_context("spawn")
            with ctx.Pool(min(workers, len(jobs))) as pool:
                for r in pool.imap(worker, jobs):
                    results.extend(r)
                    if bar is not None:
                        bar.update(len(r))
        else:
            try:
                for job in jobs:
                    r = worker(job)
                    results.extend(r)
                    if bar is not None:
                        bar.update(len(r))
            finally:
                _close_batch_envs()
    finally:
        if bar is not None:
            bar.close()
    n = len(starts)
    return {name: results[k * n:(k + 1) * n] for k, name in enumerate(agent_paths)}
