"""The paper's section-4 experiment on BallChase-v0, in named stages, top to bottom (cleanrl style).

1. :func:`collect_data`: experience with random actions, each held until the next update
   time (section 3.3, :class:`cvq.UpdateTiming`), in ``collect_streams`` seeded streams on
   both cores (:func:`cvq.streams.collect_streams`), explored as the env recommends
   (:class:`cvq.envs.collection.BallChaseCollection`, its fields set by ``Args``; by default
   episodes restarted on ball lost / time limit only, the goal being a rewarding state the
   exploration passes through, with ``collect_goal="terminal"`` on goal too). Collection uses ``camera="analytic"`` by
   default: the same camera model as the rendered pipeline, projected instead of rendered and
   segmented, and faster (their agreement and speeds: docs/environment.md).
2. :func:`train_agents`: :class:`cvq.ContinuousQ` and :class:`cvq.TabularQ` on that same data
   set (the paper: "we prepared the same data of experiences, and give them to the both
   methods"): by default a 9 x 9 state grid over the 256 x 220 image, 5 x 5 action grid over [-1, 1]^2,
   alpha 0.2, gamma 0.9, replayed offline (in the recorded order) until the greedy policy
   snapshot ``greedy_indices()`` has not changed for ``patience`` sweeps. A third method,
   ``cvq_annealed``, is an enhancement beyond the 1999 paper: the same learner on the same
   data, its replay continued with a decreasing step size (:meth:`cvq.Agent.anneal`), the
   experiences inside the goal disc replayed from the goal (``Args.goal_attribution``); with
   ``refine_rounds > 0`` its state grid is also refined where the greedy action is
   discontinuous, as the authors' follow-ups do (Takeda et al. 2000, 2001;
   :meth:`cvq.Agent.refine`, :mod:`cvq.refinement`).
3. :func:`step_responses` (figures 7 and 8): ball 3 m away, the greedy policies acting on
   every frame through the rendered camera.
4. :func:`batch_runs`: ``batch_starts`` seeded starts, ball 3 m away, bearings spread evenly
   across the view, for the metrics (protocol: :mod:`cvq.paper.evaluation`).
5. :func:`make_figures`: figures 5-9.
6. :func:`write_metrics`: ``metrics.json`` (with its :mod:`provenance <cvq.paper.provenance>`),
   ``metrics.txt``, ``batch_runs.json``.

Every stage takes the :class:`Run` (``Run.start(args)``: the settings checked, the output
folder made) and adds what it makes to it: the data set and :class:`Setup`, the agents, the step
responses, the starts and their statistics, the figures, the times, the metrics. :func:`run`
calls them in this order; the notebook calls them one by one.
"""
from __future__ import annotations

import functools
import json
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from cvq import _core, refinement
from cvq.agent import Agent
from cvq.goal import attribute_to_goal
from cvq.data import Dataset
from cvq.streams import collect_streams
from cvq.timing import TimingSpec
from cvq.envs import GOAL
from cvq.envs.collection import BallChaseCollection
from cvq.paper import run_folder
from cvq.paper.args import COLLECT_GOAL_MODES, Args, check_fields
from cvq.paper.provenance import provenance, reproduce_command
from cvq.paper.evaluation import (evaluate_batch, evaluate_batches, fps_of, goal_tolerance_of, make_env, run_policy,
                                  run_stats, start_list, summarize, widest_bearing)
from cvq.paper.metrics import (TABLE_ROWS, TASK_FLAGS, dataset_metrics, format_table, goal_vertex_report, method_metrics,
                               refine_report, replay_summary, task_stats)

__all__ = ["Args", "Setup", "Run", "check", "run", "collect_data", "train_agents", "step_responses",
           "batch_runs", "make_figures", "write_metrics", "make_agent", "train", "batch_starts", "format_table",
           "method_metrics", "fig9_run", "goal_vertex_report", "data_figures", "step_figures",
           "chase_figure", "refine_report", "replay_summary", "collection_spec", "collection_env", "timing_spec",
           "METHODS", "TASK_FLAGS", "COLLECT_GOAL_MODES", "task_stats",
           # the evaluation protocol, re-exported for the notebook and scripts
           "make_env", "goal_tolerance_of", "fps_of", "widest_bearing", "run_policy", "run_stats",
           "summarize", "evaluate_batch"]

#: the methods compared, in the order of every table: the paper's, its baseline, and the
#: paper's learner with annealed replay (and a refined grid when ``refine_rounds > 0``)
METHODS = ("cvq", "tabular", "cvq_annealed")


@dataclass
class Setup:
    """What the collection env tells the later stages."""

    observation_space: Any
    action_space: Any
    goal_tolerance: Optional[float]
    """the env's goal tolerance (px; None for the shoot task, which has none)"""
    eval_frames: int
    """frames of every evaluation run"""
    max_bearing: Optional[float]
    """widest bearing (deg) at which a ball step_distance away is still in view (None: shoot)"""
    fps: float
    """the env's frames per second (its ``render_fps``): every time in seconds is frames / fps"""


@dataclass
class Run:
    """One reproduction, filled in stage by stage: each stage reads what the earlier ones left
    and adds its own. Make one with :meth:`start`."""

    args: Args
    out: Path
    quiet: bool = False
    """no progress lines (stderr) and no printed table"""
    data: Optional[Dataset] = None
    """stage 1: the data set"""
    setup: Optional[Setup] = None
    """stage 1: what the collection env tells the later stages"""
    agents: Dict[str, Agent] = field(default_factory=dict)
    """stage 2: the trained agent of every method"""
    step: Dict[str, Dict[str, Any]] = field(default_factory=dict)
    """stage 3: every method's step response (:func:`run_policy`'s record)"""
    starts: List[Dict[str, Any]] = field(default_factory=list)
    """stage 4: the seeded starts of the batch"""
    per_start: Dict[str, List[Dict[str, Any]]] = field(default_factory=dict)
    """stage 4: every method's statistics per start (:func:`run_stats`)"""
    figures: Dict[str, Path] = field(default_factory=dict)
    """stage 5: the figures written, by name"""
    times: Dict[str, float] = field(default_factory=dict)
    """seconds per stage (``collect_s``, ..., ``total_s``), as :func:`run` measures them"""
    metrics: Optional[Dict[str, Any]] = None
    """stage 6: what ``metrics.json`` holds"""
    provenance: Optional[Dict[str, Any]] = None
    """the command, commit, versions and machine, as :meth:`start` found them"""

    @classmethod
    def start(cls, args: Args, quiet: bool = False) -> "Run":
        """Check every setting of ``args`` (:func:`check`), then make the output folder and note
        the provenance (:mod:`cvq.paper.provenance`) that ``metrics.json`` keeps."""
        check(args)
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        return cls(args, out, quiet, provenance=provenance(reproduce_command(args)))


# ----------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------
def collection_spec(args: Args) -> BallChaseCollection:
    """How collection explores the env (its actions, start distances, goal mode and goal starts):
    the env's recommended collection with the settings' values (their defaults are its own)."""
    return BallChaseCollection(explore=args.explore, start_distance_range=tuple(args.collect_distance),
                               terminate_on_goal=(args.collect_goal == "terminal"),
                               goal_starts=args.collect_goal_starts)


def collection_env(args: Args):
    """The env that collection steps (through :func:`collection_spec`'s exploring), without
    gymnasium's env checker: collection steps the registered env, which the tests check."""
    return make_env(args.collect_camera, args.goal_tolerance, disable_env_checker=True)


def check(args: Args) -> None:
    """Every setting of ``args`` checked before anything runs: each field of its type and in its
    range (:func:`cvq.paper.args.check_fields`), the collection env built from the settings (it
    checks the start distances), the step and figure-9 distances as the env's reset checks them,
    an agent built on the settings' grids with its learner (alpha, gamma) and time to update
    (timeout, hysteresis), and the refinement settings as :func:`cvq.refinement.refine` checks
    them. Raises TypeError / ValueError naming the setting; nothing is written. The shoot task's
    checks are :func:`cvq.paper.shoot.check`'s."""
    check_fields(args)
    if args.task == "shoot":
        from cvq.paper import shoot

        return shoot.check(args)
    try:
        collection_spec(args)
    except (TypeError, ValueError) as e:
        raise type(e)(f"collect_distance={tuple(args.collect_distance)}: {e}") from None
    env = collection_env(args)
    try:
        task = env.unwrapped.task
        for key in ("step_distance", "fig9_distance"):
            task.check_distance(key, getattr(args, key))
        if abs(args.fig9_push_speed) > task.MAX_PUSH_SPEED:
            raise ValueError(f"fig9_push_speed must be at most {task.MAX_PUSH_SPEED} m/s, got {args.fig9_push_speed}")
        grid = make_agent(env, "cvq", args).state_grid
        try:
            make_agent(env, "cvq_annealed", args)
        except ValueError as e:
            raise ValueError(f"goal_box={args.goal_box}: {e}") from None
        try:
            _core.check_refinement(grid, np.asarray([GOAL]), args.refine_threshold, args.refine_min_experiences,
                                   refinement.VERTEX_FACTOR * len(grid))
        except _core.ArgumentError as e:
            raise ValueError(f"refine_{e}") from None
    finally:
        env.close()


def timing_spec(args: Args) -> TimingSpec:
    """The time to update of every agent and of the collection (section 3.3), from the settings."""
    return TimingSpec(timeout=args.timeout, hysteresis=args.hysteresis)


def batch_starts(args: Args, max_bearing: float) -> List[Dict[str, Any]]:
    """The seeded evaluation starts: bearings evenly spread over +-bearing_fraction*max_bearing."""
    return start_list(args.seed, args.batch_starts, args.step_distance, args.bearing_fraction * max_bearing)


def make_agent(spaces_of, method: str, args: Args) -> Agent:
    """An agent for ``method`` (one of :data:`METHODS`) on the paper's grids; ``spaces_of`` is an
    env or a :class:`Setup`. ``cvq_annealed`` starts as ``cvq`` (with ``args.goal_box``, on a
    state grid with the goal's box added, sized by the env's goal tolerance): :func:`train`
    anneals it."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    agent = Agent(spaces_of.observation_space, spaces_of.action_space, state_num=args.state_num,
                  action_num=args.action_num, method="cvq" if method == "cvq_annealed" else method,
                  alpha=args.alpha, gamma=args.gamma, seed=args.seed, timing=timing_spec(args),
                  interpolation=args.interpolation)
    if method == "cvq_annealed" and args.goal_box is not None:
        tolerance = spaces_of.goal_tolerance if isinstance(spaces_of, Setup) else goal_tolerance_of(spaces_of)
        agent.refine_around(GOAL, args.goal_box * tolerance)
    return agent


def train(agent: Agent, data: Dataset, args: Args, enhanced: bool = False,
          goal_tolerance: Optional[float] = None) -> Dict[str, Any]:
    """Offline replay of ``data`` until ``agent``'s greedy policy is stable (see Agent.fit);
    ``enhanced``: the ``cvq_annealed`` method, its replay annealed (Agent.anneal,
    ``args.anneal_*``) after ``args.refine_rounds`` rounds of refinement (Agent.refine,
    ``args.refine_*``; none by default), with ``args.goal_attribution`` its experiences inside
    the goal disc (``goal_tolerance``, the env's, px; by default the data set's
    ``meta["goal_tolerance"]``) replayed from the goal itself."""
    shuffle = args.seed if args.shuffle else None
    if not enhanced:
        return agent.fit(data, max_sweeps=args.max_sweeps, patience=args.patience, shuffle=shuffle,
                         progress=args.progress)
    if args.goal_attribution is not None and args.task == "chase":  # shoot's goal is on the field, not in the image
        if goal_tolerance is None:  # collect_data notes the env's tolerance in the data set
            goal_tolerance = getattr(data, "meta", {}).get("goal_tolerance")
        if goal_tolerance is None:
            raise ValueError("train: goal_attribution needs the env's goal_tolerance (px)")
        data = attribute_to_goal(data, GOAL, args.goal_attribution * goal_tolerance)
    agent.refine(data, rounds=args.refine_rounds, threshold=args.refine_threshold,
                 min_experiences=args.refine_min_experiences, max_sweeps=args.max_sweeps,
                 patience=args.patience, shuffle=shuffle, progress=args.progress)
    if args.anneal_halvings is not None:
        agent.anneal(data, halvings=args.anneal_halvings, every=args.anneal_every, tail=args.anneal_tail,
                     shuffle=shuffle, progress=args.progress)
    return agent.history


def _log(msg: str, quiet: bool) -> None:
    """Progress lines go to stderr, with the progress bars; stdout keeps the results."""
    if not quiet:
        print(msg, file=sys.stderr, flush=True)


def _need(run: Run, *names: str) -> None:
    """A stage called before the stages it reads from: say which to call first."""
    stage = {"data": "collect_data", "setup": "collect_data", "agents": "train_agents",
             "step": "step_responses", "per_start": "batch_runs"}
    missing = [n for n in names if getattr(run, n) is None or getattr(run, n) == {}]
    if missing:
        raise RuntimeError(f"the run has no {', '.join(missing)} yet: call "
                           f"{', '.join(dict.fromkeys(stage[n] for n in missing))} first")


def explore(run: Run, env: Any, make_env: Callable[[], Any], collection: Any, info_flags: Sequence[str],
            message: str) -> Dataset:
    """The random exploration as ``collection`` says, on the grids and the time to update of the
    run's agents (``env`` is one collection env), in ``collect_streams`` seeded streams of
    ``make_env``'s envs on up to ``workers`` processes (:func:`cvq.streams.collect_streams`: the
    same data set whatever ``workers`` is); every task's stage 1, ``message`` its progress line."""
    args = run.args
    probe = make_agent(env, "cvq", args)
    _log(message, run.quiet)
    return collect_streams(make_env, args.collect_frames, streams=args.collect_streams, workers=args.workers,
                           seed=args.seed, state_grid=probe.state_grid, timing=probe.timing_spec,
                           progress=args.progress, collection=collection, action_grid=probe.action_grid,
                           info_flags=info_flags)


# ----------------------------------------------------------------------------------------
# the stages
# ----------------------------------------------------------------------------------------
def collect_data(run: Run) -> Dataset:
    """Stage 1: random exploration held until each update time, in ``collect_streams`` seeded
    streams on up to ``workers`` processes (:func:`explore`); writes ``dataset.npz``; sets
    ``run.data`` and ``run.setup``. The shoot task's: :func:`cvq.paper.shoot.collect_data`."""
    args = run.args
    if args.task == "shoot":
        from cvq.paper import shoot

        return shoot.collect_data(run)
    env = collection_env(args)
    try:
        data = explore(run, env, functools.partial(collection_env, args), collection_spec(args), TASK_FLAGS,
                       f"[1/6] collecting {args.collect_frames} frames of random exploration in {args.collect_streams} "
                       f"stream(s) ({args.collect_camera} camera, goal {args.collect_goal}, {args.explore} actions) ...")
        frames = args.eval_frames if args.eval_frames is not None else env.spec.max_episode_steps
        run.setup = Setup(env.observation_space, env.action_space, goal_tolerance_of(env), int(frames),
                          widest_bearing(env, args.step_distance), fps_of(env))
    finally:
        env.close()
    data.meta.update({"camera": args.collect_camera, "goal_tolerance": run.setup.goal_tolerance})
    data.save(run.out / "dataset.npz")
    _log(f"      {len(data)} experiences, {data.meta['episodes_started']} episodes", run.quiet)
    if len(data) == 0:  # known only once collected: no update interval closed within collect_frames
        raise ValueError(f"collect_frames={args.collect_frames} gave no experience (no update interval "
                         f"closed): collect more frames")
    run.data = data
    return data


def train_agents(run: Run) -> Dict[str, Agent]:
    """Stage 2: every method on the same data set; writes ``agent_<method>.npz``; sets
    ``run.agents``. The replay history of each is its agent's ``history``."""
    _need(run, "data", "setup")
    for method in METHODS:
        _log(f"[2/6] training {method} by offline replay ...", run.quiet)
        agent = make_agent(run.setup, method, run.args)
        h = train(agent, run.data, run.args, enhanced=(method == "cvq_annealed"),
                  goal_tolerance=run.setup.goal_tolerance)
        agent.save(run.out / f"agent_{method}.npz")
        run.agents[method] = agent
        sweeps, stable = replay_summary(agent)
        _log(f"      {sweeps} sweeps, {'stable' if stable else 'NOT stable (max_sweeps reached)'}"
             + (f"; grid {' x '.join(map(str, agent.state_grid.shape))}" if "refine" in h else ""), run.quiet)
    return run.agents


def step_responses(run: Run) -> Dict[str, Dict[str, Any]]:
    """Stage 3: each greedy policy from the paper's start, through the rendered camera; sets
    ``run.step``."""
    _need(run, "setup", "agents")
    args, setup = run.args, run.setup
    _log(f"[3/6] step response: ball {args.step_distance} m away at {args.step_bearing} deg, "
         f"rendered camera ...", run.quiet)
    env = make_env("render", args.goal_tolerance)
    try:
        run.step = {m: run_policy(env, a, seed=args.seed, distance=args.step_distance, bearing=args.step_bearing,
                                  frames=setup.eval_frames, goal_tolerance=setup.goal_tolerance)
                    for m, a in run.agents.items()}
    finally:
        env.close()
    return run.step


def batch_runs(run: Run, methods: Optional[Sequence[str]] = None) -> Dict[str, List[Dict[str, Any]]]:
    """Stage 4: the seeded starts for every method's saved agent (``methods``: default, the
    run's agents); sets ``run.starts`` and ``run.per_start`` (returned). The shoot task's:
    :func:`cvq.paper.shoot.evaluate`, every learner and the random baseline."""
    if run.args.task == "shoot":
        from cvq.paper import shoot

        return shoot.evaluate(run)
    _need(run, "setup")
    args, setup = run.args, run.setup
    methods = tuple(run.agents) if methods is None else tuple(methods)
    run.starts = batch_starts(args, setup.max_bearing)
    _log(f"[4/6] {len(run.starts)} seeded starts ({args.batch_camera} camera, bearings within "
         f"+-{args.bearing_fraction * setup.max_bearing:.1f} deg) ...", run.quiet)
    # one pool for every method, in jobs of 2 starts: the last jobs leave no core idle for long
    run.per_start = evaluate_batches({m: run.out / f"agent_{m}.npz" for m in methods}, run.starts,
                                     camera=args.batch_camera, goal_tolerance=args.goal_tolerance,
                                     frames=setup.eval_frames, workers=args.workers, progress=args.progress,
                                     desc="batch", chunk=2)
    return run.per_start


FIGURE_FILES = {"fig5": "fig5_centroids.png", "fig6": "fig6_actions.png", "fig7": "fig7_step_response.png",
                "fig8": "fig8_motor_commands.png", "fig9": "fig9_chase.png"}
"""The PNG file of each figure ``cvq reproduce`` writes."""


def _written(out: Path, **draw: Any) -> Dict[str, Path]:
    """Each figure of ``draw`` (a name of FIGURE_FILES -> a function of the path) written to ``out``."""
    paths = {name: out / FIGURE_FILES[name] for name in draw}
    for name, fn in draw.items():
        fn(paths[name])
    return paths


def data_figures(data: Dataset, agent: Agent, out: Path) -> Dict[str, Path]:
    """Figures 5 and 6: where the ball was seen, and which torques were tried."""
    from cvq.paper import plots

    return _written(out, fig5=lambda p: plots.centroid_distribution(data, agent.state_grid, p),
                    fig6=lambda p: plots.action_distribution(data, agent.action_grid, p))


def step_figures(step: Dict[str, Dict[str, Any]], setup: Setup, out: Path) -> Dict[str, Path]:
    """Figures 7 and 8: the step responses' centroid error and motor commands."""
    from cvq.paper import plots

    return _written(out, fig7=lambda p: plots.step_response_error(step, setup.goal_tolerance, p, fps=setup.fps),
                    fig8=lambda p: plots.motor_commands(step, p, fps=setup.fps))


def chase_figure(args: Args, agent: Agent, setup: Setup, out: Path) -> Dict[str, Path]:
    """Figure 9: the policy chasing a ball pushed from one side to the other."""
    from cvq.paper import plots

    return _written(out, fig9=lambda p: plots.chase_strip(fig9_run(args, agent, setup), p, fps=setup.fps,
                                                          push_frame=args.fig9_push_frame))


def make_figures(run: Run) -> Dict[str, Path]:
    """Stage 5: figures 5-9 as PNG files in ``run.out``; adds them to ``run.figures``. The shoot
    task's: :func:`cvq.paper.shoot.make_figures`."""
    if run.args.task == "shoot":
        from cvq.paper import shoot

        return shoot.make_figures(run)
    _need(run, "data", "setup", "agents", "step")
    _log("[5/6] figures ...", run.quiet)
    cvq = run.agents["cvq"]
    run.figures.update({**data_figures(run.data, cvq, run.out),
                        **step_figures(run.step, run.setup, run.out),
                        **chase_figure(run.args, cvq, run.setup, run.out)})
    return run.figures


def fig9_run(args: Args, agent: Agent, setup: Setup) -> Dict[str, Any]:
    """Figure 9's run: the ball starts on the left and is pushed to the right part way through."""
    env = make_env("render", args.goal_tolerance, render_mode="rgb_array")
    try:
        return run_policy(env, agent, seed=args.seed, distance=args.fig9_distance,
                          bearing=0.7 * setup.max_bearing, frames=args.fig9_frames,
                          goal_tolerance=setup.goal_tolerance,
                          push=(args.fig9_push_frame, fig9_push_velocity(args)),
                          capture=fig9_capture_frames(args), third_person=True)
    finally:
        env.close()


def write_metrics(run: Run) -> Dict[str, Any]:
    """Stage 6: ``metrics.json``, ``batch_runs.json`` and ``metrics.txt`` (the printed table);
    sets ``run.metrics`` (returned). The shoot task's: :func:`cvq.paper.shoot.write_metrics`."""
    if run.args.task == "shoot":
        from cvq.paper import shoot

        return shoot.write_metrics(run)
    _need(run, "data", "setup", "agents", "step", "per_start")
    args, setup = run.args, run.setup
    metrics: Dict[str, Any] = {m: method_metrics(a, run.per_start[m], run.step[m], setup.fps)
                               for m, a in run.agents.items()}
    metrics["dataset"] = dataset_metrics(run.data, run.agents["cvq"])
    metrics["config"] = {**asdict(replace(args, eval_frames=setup.eval_frames)),
                         "goal_tolerance_px": setup.goal_tolerance, "max_view_bearing_deg": setup.max_bearing}
    return save_metrics(run, metrics)


def save_metrics(run: Run, metrics: Dict[str, Any], rows: Sequence[Tuple[str, str]] = TABLE_ROWS) -> Dict[str, Any]:
    """``metrics`` with the run's times, figures and provenance, written to ``metrics.json``, the
    starts' statistics to ``batch_runs.json`` and the table of ``rows`` to ``metrics.txt`` (and
    printed); sets ``run.metrics`` (returned). Every task's last stage."""
    metrics["runtime_s"] = {k: round(v, 2) for k, v in run.times.items()}
    metrics["figures"] = {k: Path(v).name for k, v in run.figures.items()}
    metrics["provenance"] = run.provenance or provenance(reproduce_command(run.args))
    with open(run.out / "metrics.json", "w") as f:
        json.dump(metrics, f, indent=2)
    with open(run.out / "batch_runs.json", "w") as f:
        json.dump({"starts": run.starts, **run.per_start}, f, indent=1)
    table = format_table(metrics, rows)
    (run.out / "metrics.txt").write_text(table + "\n")
    if not run.quiet:
        print("\n" + table, flush=True)
    run.metrics = metrics
    return metrics


def run(args: Args, quiet: bool = False, overwrite: bool = False) -> Dict[str, Any]:
    """Run the whole experiment; write everything to ``args.out``; return the metrics dict.

    Every setting is checked first (:func:`check`), and the folder (:func:`cvq.paper.run_folder.check_out`:
    one that holds another run's files needs ``overwrite``): a bad one raises before anything
    is written. The stages write into a staging folder beside ``args.out``, whose files move
    into ``args.out`` once the run has finished, so the folder never mixes two runs; Ctrl-C
    raises :class:`cvq.paper.run_folder.RunStopped` (a KeyboardInterrupt) naming the staging
    folder that keeps the finished stages, ``args.out`` unchanged."""
    t_all = time.perf_counter()
    check(args)
    out = run_folder.check_out(args.out, overwrite)
    with run_folder.staged(out) as staging:
        r = Run(args, staging, quiet)
        stages = [("collect", collect_data), ("train", train_agents), ("step_response", step_responses),
                  ("batch", batch_runs), ("figures", make_figures if args.figures else None)]
        if args.task == "shoot":  # no step response: its evaluation is the batch over difficulties
            stages.pop(2)
        for name, stage in stages:
            clock = time.perf_counter()
            if stage is not None:
                stage(r)
            r.times[f"{name}_s"] = time.perf_counter() - clock
        r.times["total_s"] = time.perf_counter() - t_all
        _log("[6/6] metrics ...", quiet)
        metrics = write_metrics(r)
    return metrics


def fig9_capture_frames(args: Args) -> List[int]:
    """Frames shown in figure 9: two before the push, the push, five after it, the last."""
    p, n = args.fig9_push_frame, args.fig9_frames
    cand = [0, p // 2, p, p + 8, p + 16, p + 30, p + 60, n]
    return sorted({min(max(c, 0), n) for c in cand})


def fig9_push_velocity(args: Args) -> Tuple[float, float]:
    """Velocity (robot frame, m/s: x forward, y left) that pushes the ball to the right."""
    return (0.0, -float(args.fig9_push_speed))
