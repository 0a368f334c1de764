"""The paper's section-4 experiment on BallChase-v0, top to bottom (cleanrl style).

1. **Collect** experience with random actions, each held until the next update time
   (section 3.3, :class:`cvq.UpdateTiming`), episodes restarted on goal / ball lost / time limit
   (``collect_goal="continue"``: on ball lost / time limit only, the goal being a rewarding state
   the exploration passes through).
   Collection uses ``camera="analytic"`` by default: the same camera model as the rendered
   pipeline, projected instead of rendered and segmented (agreement within 1 px where the ball
   is fully in view, see the env), about two orders of magnitude faster.
2. **Train** :class:`cvq.ContinuousQ` and :class:`cvq.TabularQ` on that same data set (the
   paper: "we prepared the same data of experiences, and give them to the both methods"):
   9 x 9 state grid over the 256 x 220 image, 5 x 5 action grid over [-1, 1]^2, alpha 0.2,
   gamma 0.9, replayed offline (in the recorded order) until the greedy policy snapshot
   ``greedy_indices()`` has not changed for ``patience`` sweeps.
3. **Step response** (figures 7 and 8): ball 3 m away, both greedy policies acting on every
   frame through the rendered camera.
4. **Batch**: ``batch_starts`` seeded starts, ball 3 m away, bearings spread evenly across the
   view, for the metrics.
5. **Figures** 5-9 and ``metrics.json``.

Evaluation protocol (fixed before looking at results): each evaluation run lasts
``eval_frames`` frames (default: the env's registered time limit, 400 frames = 13.3 s; the
paper's figure 7 spans 250), acting greedily
every frame. Reaching the goal does not stop the run (a step response shows settling: overshoot
and oscillation around the goal count); losing the ball does. Metrics per method:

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
"""
from __future__ import annotations

import json
import math
import multiprocessing as mp
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from cvq import _core
from cvq.agent import Agent
from cvq.data import EXPLORE_MODES, Dataset, collect

__all__ = ["Args", "run", "run_policy", "evaluate_batch", "summarize", "train", "GOAL", "format_table"]

GOAL = np.array([128.0, 110.0])
COLLECT_GOAL_MODES = ("terminal", "continue")
ENV_ID = "cvq/BallChase-v0"


@dataclass
class Args:
    """Arguments of the reproduction; ``Args.quick()`` gives the --quick variant."""

    out: str = "runs/reproduce"
    """output folder (figures, metrics.json, dataset.npz, agents)"""
    seed: int = 0
    """seed of everything: collection resets and actions, learners, evaluation starts"""
    collect_frames: int = 400_000
    """frames (1/30 s each) of random exploration to collect (paper: random action selection)"""
    collect_camera: str = "analytic"
    """camera of the collection env: "analytic" (projected centroid, fast) or "render" (segmented image)"""
    collect_distance: Tuple[float, float] = (0.35, 3.0)
    """collection episodes start with the ball at a distance uniform in this range (m; the env's
    start_distance_range, bearing uniform over the env's default +-35 deg). The env's default lower
    bound, 0.8 m, leaves the image below y ~ 80 px, including the goal (ball at 0.5 m), nearly
    unexplored by random actions"""
    collect_goal: str = "terminal"
    """what the goal does during *collection* only: "terminal" (the goal frame ends the episode, as
    the env's gymnasium episode does; no experience starts at the goal) or "continue" (the env's
    terminate_on_goal=False: the goal frame pays 1 as before and the experience bootstraps, the
    episode goes on with random actions; only losing the ball or the time limit restart it, as with
    a real robot exploring through the goal). Evaluation is the same either way"""
    explore: str = "uniform"
    """how collection draws each interval's random action (paper: "action selection during the
    learning was random"): "uniform" (uniform over the continuous torque box [-1, 1]^2) or
    "representative" (uniform among the action_num representative actions, the Q-learner's action
    set A, so the exact zero torque (0, 0) is drawn 1/25 of the time with 5 x 5). Held until the
    next update time either way; both learners get the same data set; evaluation is unchanged"""
    state_num: Tuple[int, int] = (9, 9)
    """representative states per image axis (paper: 9 x 9)"""
    action_num: Tuple[int, int] = (5, 5)
    """representative torques per wheel (paper: 5 x 5 over [-1, 1]^2)"""
    alpha: float = 0.2
    """learning rate (paper: 0.2, constant)"""
    gamma: float = 0.9
    """discount factor per update interval (paper: 0.9)"""
    timeout: int = 30
    """update timing: frames without a state change before an update is forced (section 3.3)"""
    hysteresis: float = 0.01
    """update timing: fall of the dominant contribution below its maximum that marks a peak"""
    max_sweeps: int = 300
    """offline replay: at most this many sweeps over the data set"""
    patience: int = 5
    """offline replay: stop once the greedy policies have not changed for this many sweeps"""
    shuffle: bool = False
    """offline replay: shuffle each sweep (seeded) instead of the recorded order"""
    goal_tolerance: Optional[float] = None
    """goal tolerance (px) of the env; None keeps the env's default"""
    eval_frames: Optional[int] = None
    """length of every evaluation run in frames; None = the env's time limit (max_episode_steps, 400 = 13.3 s)"""
    step_distance: float = 3.0
    """step response: ball distance from the robot (m) (paper: 3 m)"""
    step_bearing: float = 10.0
    """step response: ball bearing (degrees, positive to the robot's left)"""
    batch_starts: int = 50
    """number of seeded starts for the statistics (ball step_distance away, bearings spread across the view)"""
    batch_camera: str = "render"
    """camera of the batch runs: "render" (the real pipeline) or "analytic" (faster)"""
    bearing_fraction: float = 0.8
    """batch bearings are spread evenly over +-bearing_fraction x the widest bearing still in view at step_distance"""
    workers: int = 2
    """processes for the batch runs (1 = in this process)"""
    fig9_frames: int = 240
    """figure 9: frames of the run in which the ball is pushed from one side to the other"""
    fig9_push_frame: int = 75
    """figure 9: frame at which the ball is pushed"""
    fig9_distance: float = 2.0
    """figure 9: initial ball distance (m); it starts at 0.7 x the widest visible bearing, on the left"""
    fig9_push_speed: float = 1.5
    """figure 9: sideways speed (m/s, to the robot's right) given to the ball at fig9_push_frame"""
    progress: bool = True
    """show progress bars"""
    figures: bool = True
    """write figures 5-9; False skips the figure stage (``cvq study`` runs, unless ``--figures``)"""

    @classmethod
    def quick(cls, **kw) -> "Args":
        """Small settings for tests and the notebook (< 2 min on 2 cores)."""
        base: Dict[str, Any] = dict(collect_frames=120_000, batch_starts=50, batch_camera="analytic")
        base.update(kw)
        return cls(**base)


# ----------------------------------------------------------------------------------------
# environment helpers
# ----------------------------------------------------------------------------------------
def make_env(camera: str = "analytic", goal_tolerance: Optional[float] = None, render_mode=None, **kw):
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


def widest_bearing(env, distance: float, seed: int = 0) -> float:
    """Largest bearing (degrees) at which a ball ``distance`` m away is still (at least partly)
    in view, found by bisection on the env's own reset (works for any camera geometry). The batch
    uses ``bearing_fraction`` (0.8) of it, where the ball is fully in view."""
    base = env.unwrapped

    def visible(b: float) -> bool:
        _, info = base.reset(seed=seed, options={"ball_distance": distance, "ball_bearing": b})
        return bool(info.get("ball_visible", True)) and not bool(info.get("ball_lost", False))

    if not visible(0.0):
        raise RuntimeError(f"a ball {distance} m straight ahead is not in view: check the env's camera")
    lo, hi = 0.0, 90.0
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if visible(mid):
            lo = mid
        else:
            hi = mid
    return lo


def batch_starts(args: Args, max_bearing: float) -> List[Dict[str, Any]]:
    """The seeded evaluation starts: bearings evenly spread over +-bearing_fraction*max_bearing."""
    b = args.bearing_fraction * max_bearing
    bearings = np.linspace(-b, b, args.batch_starts) if args.batch_starts > 1 else np.array([0.0])
    return [{"seed": int(args.seed * 100_003 + 10_000 + k), "ball_distance": float(args.step_distance),
             "ball_bearing": float(bearings[k])} for k in range(args.batch_starts)]


# ----------------------------------------------------------------------------------------
# training
# ----------------------------------------------------------------------------------------
def make_agent(env, method: str, args: Args) -> Agent:
    return Agent(env.observation_space, env.action_space, state_num=args.state_num,
                 action_num=args.action_num, method=method, alpha=args.alpha, gamma=args.gamma,
                 seed=args.seed, timing=True, timeout=args.timeout, hysteresis=args.hysteresis)


def train(agent: Agent, data: Dataset, args: Args) -> Dict[str, Any]:
    """Offline replay of ``data`` until ``agent``'s greedy policy is stable (see Agent.fit)."""
    return agent.fit(data, max_sweeps=args.max_sweeps, patience=args.patience,
                     shuffle=(args.seed if args.shuffle else None), progress=args.progress)


# ----------------------------------------------------------------------------------------
# evaluation
# ----------------------------------------------------------------------------------------
def run_policy(env, agent: Agent, *, seed: int, distance: float, bearing: float, frames: int,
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
        if "robot_pose" in inf and "ball_position" in inf:
            pose = np.asarray(inf["robot_pose"], dtype=np.float64)
            bx, by = np.asarray(inf["ball_position"], dtype=np.float64)[:2]
            c, s_ = math.cos(pose[2]), math.sin(pose[2])
            poses.append(pose)
            balls.append(np.array([pose[0] + c * bx - s_ * by, pose[1] + s_ * bx + c * by]))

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
    for t in range(1, frames + 1):
        if push is not None and t == push[0]:
            base.push_ball(np.asarray(push[1], dtype=np.float64))
        a = agent.act(obs)
        acts.append(np.asarray(a, dtype=np.float64))
        obs, _r, _term, _trunc, info = base.step(a)
        track(info)
        if info.get("ball_lost", False):
            lost_at = t
            break
        cents.append(np.asarray(obs, dtype=np.float64))
        err = float(np.hypot(*(cents[-1] - GOAL)))
        if first_goal is None and (info.get("goal_reached", False) or err <= goal_tolerance):
            first_goal = t
        if t in wanted:
            grab(t)
    c = np.array(cents)
    u = np.array(acts) if acts else np.zeros((0, 2))
    return {"centroid": c, "action": u, "first_goal": first_goal, "lost_at": lost_at,
            "error": np.hypot(c[:, 0] - GOAL[0], c[:, 1] - GOAL[1]), "images": images,
            "robot_pose": np.array(poses) if poses else None, "ball_world": np.array(balls) if balls else None,
            "seed": seed, "distance": distance, "bearing": bearing}


def run_stats(res: Dict[str, Any], frames: int, fps: float = 30.0) -> Dict[str, Any]:
    """Per-run statistics used by :func:`summarize`."""
    u = res["action"]
    jerk = float(np.mean(np.diff(u, axis=0) ** 2)) if len(u) >= 2 else 0.0
    lost = res["lost_at"] is not None
    success = res["first_goal"] is not None and (not lost or res["first_goal"] < res["lost_at"])
    err = res["error"]
    tail = err[-int(fps):] if not lost else None
    rest = res["centroid"][-int(fps):].mean(axis=0).tolist() if not lost else None
    return {"seed": res["seed"], "bearing": res["bearing"], "success": bool(success),
            "final_centroid_px": rest,
            "time_to_goal_s": (res["first_goal"] / fps) if success else None,
            "ball_lost": bool(lost), "lost_at_s": (res["lost_at"] / fps) if lost else None,
            "final_error_px": float(np.mean(tail)) if tail is not None else None,
            "jerk": jerk, "frames": int(len(u))}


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
    }


def _batch_worker(job) -> List[Dict[str, Any]]:
    agent_path, starts, camera, goal_tol, frames = job
    agent = Agent.load(agent_path)
    env = make_env(camera, goal_tol)
    tol = goal_tolerance_of(env)
    out = []
    try:
        for s in starts:
            res = run_policy(env, agent, seed=s["seed"], distance=s["ball_distance"],
                             bearing=s["ball_bearing"], frames=frames, goal_tolerance=tol)
            out.append(run_stats(res, frames))
    finally:
        env.close()
    return out


def evaluate_batch(agent_path: Path, starts: List[Dict[str, Any]], *, camera: str,
                   goal_tolerance: Optional[float], frames: int, workers: int = 1,
                   progress: bool = True, desc: str = "batch") -> List[Dict[str, Any]]:
    """Run every start with the saved agent; the result order is that of ``starts`` whatever
    ``workers`` is (each start is seeded on its own, so the numbers do not depend on it)."""
    chunk = 5
    jobs = [(str(agent_path), starts[i:i + chunk], camera, goal_tolerance, frames)
            for i in range(0, len(starts), chunk)]
    bar = None
    if progress:
        from tqdm.auto import tqdm  # type: ignore[import-untyped]
        bar = tqdm(total=len(starts), desc=desc, unit="start", leave=False)
    results: List[Dict[str, Any]] = []
    try:
        if workers > 1 and len(jobs) > 1:
            ctx = mp.get_context("spawn")
            with ctx.Pool(min(workers, len(jobs))) as pool:
                for r in pool.imap(_batch_worker, jobs):
                    results.extend(r)
                    if bar is not None:
                        bar.update(len(r))
        else:
            for job in jobs:
                r = _batch_worker(job)
                results.extend(r)
                if bar is not None:
                    bar.update(len(r))
    finally:
        if bar is not None:
            bar.close()
    return results


# ----------------------------------------------------------------------------------------
# the whole experiment
# ----------------------------------------------------------------------------------------
def format_table(metrics: Dict[str, Any]) -> str:
    rows = [("success_rate", "{:.0%}"), ("ball_lost_rate", "{:.0%}"), ("time_to_goal_s", "{:.2f}"),
            ("final_error_px", "{:.1f}"), ("jerk", "{:.4f}"), ("sweeps", "{:d}")]
    lines = [f"{'metric':<16}{'cvq':>12}{'tabular':>12}", "-" * 40]
    for key, fmt in rows:
        cells = []
        for m in ("cvq", "tabular"):
            v = metrics[m].get(key)
            cells.append("n/a" if v is None else fmt.format(v))
        lines.append(f"{key:<16}{cells[0]:>12}{cells[1]:>12}")
    d = metrics["dataset"]
    lines.append("-" * 40)
    if all("final_error_runs" in metrics[m] for m in ("cvq", "tabular")):
        lines.append(f"final_error_px over the runs that kept the ball: cvq {metrics['cvq']['final_error_runs']}"
                     f"/{metrics['cvq']['starts']}, tabular {metrics['tabular']['final_error_runs']}"
                     f"/{metrics['tabular']['starts']}")
    lines.append(f"data set: {d['size']} experiences from {d['frames']} frames, {d['episodes']} episodes; "
                 f"{metrics['cvq']['starts']} starts ({metrics['config']['batch_camera']} camera)")
    return "\n".join(lines)


def _log(msg: str, quiet: bool) -> None:
    if not quiet:
        print(msg, flush=True)


def run(args: Args, quiet: bool = False) -> Dict[str, Any]:
    """Run the whole experiment; write everything to ``args.out``; return the metrics dict."""
    from cvq import plots

    t_all = time.perf_counter()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    times: Dict[str, float] = {}

    # 1. collect -----------------------------------------------------------------------
    t0 = time.perf_counter()
    if args.collect_goal not in COLLECT_GOAL_MODES:
        raise ValueError(f"collect_goal must be one of {COLLECT_GOAL_MODES}, got {args.collect_goal!r}")
    if args.explore not in EXPLORE_MODES:
        raise ValueError(f"explore must be one of {EXPLORE_MODES}, got {args.explore!r}")
    env = make_env(args.collect_camera, args.goal_tolerance,
                   start_distance_range=tuple(args.collect_distance),
                   terminate_on_goal=(args.collect_goal == "terminal"))
    probe = make_agent(env, "cvq", args)
    _log(f"[1/5] collecting {args.collect_frames} frames of random exploration "
         f"({args.collect_camera} camera, goal {args.collect_goal}, {args.explore} actions) ...", quiet)
    data = collect(env, args.collect_frames, seed=args.seed, state_grid=probe.state_grid,
                   timeout=args.timeout, hysteresis=args.hysteresis, progress=args.progress,
                   explore=args.explore, action_grid=probe.action_grid)
    goal_tol = goal_tolerance_of(env)
    frames = int(args.eval_frames if args.eval_frames is not None else env.spec.max_episode_steps)
    args = replace(args, eval_frames=frames)
    max_bearing = widest_bearing(env, args.step_distance, seed=args.seed)
    env_fps = float(env.metadata.get("render_fps", 30))
    data.meta.update({"camera": args.collect_camera, "goal_tolerance": goal_tol})
    data_path = data.save(out / "dataset.npz")
    times["collect_s"] = time.perf_counter() - t0
    _log(f"      {len(data)} experiences, {data.meta['episodes_started']} episodes "
         f"({times['collect_s']:.1f} s)", quiet)

    # 2. train ---------------------------------------------------------------------------
    t0 = time.perf_counter()
    agents: Dict[str, Agent] = {}
    hist: Dict[str, Dict[str, Any]] = {}
    for method in ("cvq", "tabular"):
        _log(f"[2/5] training {method} by offline replay ...", quiet)
        agents[method] = make_agent(env, method, args)
        hist[method] = train(agents[method], data, args)
        agents[method].save(out / f"agent_{method}.npz")
        _log(f"      {hist[method]['sweeps']} sweeps, "
             f"{'stable' if hist[method]['converged'] else 'NOT stable (max_sweeps reached)'}", quiet)
    env.close()
    times["train_s"] = time.perf_counter() - t0

    # 3. step response (rendered) ---------------------------------------------------------
    t0 = time.perf_counter()
    _log(f"[3/5] step response: ball {args.step_distance} m away at {args.step_bearing} deg, "
         f"rendered camera ...", quiet)
    renv = make_env("render", args.goal_tolerance)
    step: Dict[str, Dict[str, Any]] = {}
    for method in ("cvq", "tabular"):
        step[method] = run_policy(renv, agents[method], seed=args.seed, distance=args.step_distance,
                                  bearing=args.step_bearing, frames=frames, goal_tolerance=goal_tol)
    renv.close()
    times["step_response_s"] = time.perf_counter() - t0

    # 4. batch ---------------------------------------------------------------------------
    t0 = time.perf_counter()
    starts = batch_starts(args, max_bearing)
    _log(f"[4/5] {len(starts)} seeded starts ({args.batch_camera} camera, bearings within "
         f"+-{args.bearing_fraction * max_bearing:.1f} deg) ...", quiet)
    per_start: Dict[str, List[Dict[str, Any]]] = {}
    for method in ("cvq", "tabular"):
        per_start[method] = evaluate_batch(out / f"agent_{method}.npz", starts, camera=args.batch_camera,
                                           goal_tolerance=args.goal_tolerance, frames=frames,
                                           workers=args.workers, progress=args.progress, desc=f"batch {method}")
    times["batch_s"] = time.perf_counter() - t0

    # 5. figures ---------------------------------------------------------------------------
    figs = {}
    if args.figures:
        t0 = time.perf_counter()
        _log("[5/5] figures ...", quiet)
        figs["fig5"] = plots.centroid_distribution(data, agents["cvq"].state_grid, out / "fig5_centroids.png")
        figs["fig6"] = plots.action_distribution(data, agents["cvq"].action_grid, out / "fig6_actions.png")
        figs["fig7"] = plots.step_response_error(step, goal_tol, out / "fig7_step_response.png", fps=env_fps)
        figs["fig8"] = plots.motor_commands(step, out / "fig8_motor_commands.png", fps=env_fps)
        fenv = make_env("render", args.goal_tolerance, render_mode="rgb_array")
        push_v = fig9_push_velocity(args)
        capture = fig9_capture_frames(args)
        fig9_run = run_policy(fenv, agents["cvq"], seed=args.seed, distance=args.fig9_distance,
                              bearing=0.7 * max_bearing, frames=args.fig9_frames, goal_tolerance=goal_tol,
                              push=(args.fig9_push_frame, push_v), capture=capture, third_person=True)
        fenv.close()
        figs["fig9"] = plots.chase_strip(fig9_run, out / "fig9_chase.png", fps=env_fps,
                                         push_frame=args.fig9_push_frame)
        times["figures_s"] = time.perf_counter() - t0
    times["total_s"] = time.perf_counter() - t_all

    metrics: Dict[str, Any] = {}
    for method in ("cvq", "tabular"):
        m = summarize(per_start[method])
        m["sweeps"] = hist[method]["sweeps"]
        m["converged"] = hist[method]["converged"]
        m["goal_vertex"] = goal_vertex_report(agents[method])
        sr = run_stats(step[method], frames)
        m["step_response"] = {k: sr[k] for k in ("success", "time_to_goal_s", "final_error_px", "jerk", "ball_lost")}
        metrics[method] = m
    metrics["dataset"] = {"size": len(data), "frames": data.meta["frames"],
                          "episodes": data.meta["episodes_started"],
                          "episodes_goal": data.meta["episodes_goal"],
                          "goal_frames": data.meta["goal_frames"],
                          "episodes_visiting_goal": data.meta["episodes_visiting_goal"],
                          "experiences_rewarded": int((data.r > 0).sum()),
                          "experiences_from_goal_vertex": goal_vertex_experiences(data, agents["cvq"]),
                          "episodes_ball_lost": data.meta["episodes_ball_lost"],
                          "fire_reasons": data.meta["fire_reasons"], "path": data_path.name}
    cfg = asdict(args)
    cfg.update({"goal_tolerance_px": goal_tol, "max_view_bearing_deg": max_bearing})
    metrics["config"] = cfg
    metrics["runtime_s"] = {k: round(v, 2) for k, v in times.items()}
    metrics["figures"] = {k: Path(v).name for k, v in figs.items()}
    with open(out / "metrics.json", "w") as f:
        json.dump(metrics, f, indent=2)
    with open(out / "batch_runs.json", "w") as f:
        json.dump({"starts": starts, **per_start}, f, indent=1)
    table = format_table(metrics)
    (out / "metrics.txt").write_text(table + "\n")
    _log("\n" + table, quiet)
    return metrics


def goal_vertex_report(agent: Agent) -> Dict[str, Any]:
    """The learned values at the representative state on the goal (128, 110): its best
    representative action and how flat its row of Q values is (max - min, and the gap between
    the best and the second best). With ``collect_goal="terminal"`` no experience starts inside
    the goal (the episode ends there), so this row is learned only from starts around it, from
    every side."""
    i = int(agent.state_grid.nearest(GOAL))
    row = np.asarray(agent.q)[i]
    order = np.argsort(row)[::-1]
    return {"vertex": np.asarray(agent.state_grid.vertices[i]).tolist(),
            "best_action": np.asarray(agent.action_grid.vertices[int(order[0])]).tolist(),
            "q_max": float(row[order[0]]), "q_min": float(row.min()),
            "best_minus_second": float(row[order[0]] - row[order[1]])}


def goal_vertex_experiences(data: Dataset, agent: Agent) -> int:
    """How many experiences start nearest to the goal vertex (its Voronoi cell on the grid)."""
    i = int(agent.state_grid.nearest(GOAL))
    if len(data) == 0:
        return 0
    return int(sum(int(agent.state_grid.nearest(x)) == i for x in data.x))


def fig9_capture_frames(args: Args) -> List[int]:
    """Frames shown in figure 9: two before the push, the push, five after it, the last."""
    p, n = args.fig9_push_frame, args.fig9_frames
    cand = [0, p // 2, p, p + 8, p + 16, p + 30, p + 60, n]
    return sorted({min(max(c, 0), n) for c in cand})


def fig9_push_velocity(args: Args) -> Tuple[float, float]:
    """Velocity (robot frame, m/s: x forward, y left) that pushes the ball to the right."""
    return (0.0, -float(args.fig9_push_speed))
