"""The figures of ``cvq reproduce --task shoot``: success against difficulty (one curve per method),
the paths from above of a few starts (robot and ball, the goal drawn), and a strip of camera
frames of one shot. Drawn as :mod:`cvq.paper.plots` draws (no pyplot)."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Sequence

import numpy as np
from matplotlib.patches import Rectangle

from cvq.envs.shoot_task import BallShootTask
from cvq.paper import plots
from cvq.paper.shoot_eval import DIFFICULTY_BINS, make_shoot_env, run_shot

__all__ = ["FIGURE_FILES", "success_by_difficulty", "paths_from_above", "shot_strip", "figure_method",
           "shoot_figures"]

FIGURE_FILES = {"success": "shoot_success.png", "paths": "shoot_paths.png", "strip": "shoot_strip.png"}
"""The PNG file of each figure ``cvq reproduce --task shoot`` writes."""
COLORS = {**plots.COLORS, "random": "0.5"}
LABELS = {**plots.LABELS, "random": "random held actions (the collection's)"}
#: the starts drawn from above: their index among the evaluation starts, as a share of the list
PATH_SHARES = (0.0, 0.3, 0.6, 1.0)


def success_by_difficulty(per_start: Dict[str, List[Dict[str, Any]]], path: plots.PathLike = None):
    """Success rate per difficulty bin, one curve per method."""
    fig, ax = plots.subplots(1, 1, figsize=(6.0, 3.8))
    edges = np.asarray(DIFFICULTY_BINS)
    centres = 0.5 * (edges[:-1] + edges[1:])
    for m, stats in per_start.items():
        d = np.array([s["difficulty"] for s in stats])
        ok = np.array([s["success"] for s in stats], dtype=float)
        idx = np.clip(np.searchsorted(edges, d, side="right") - 1, 0, len(centres) - 1)
        rate = [ok[idx == i].mean() if np.any(idx == i) else np.nan for i in range(len(centres))]
        ax.plot(centres, rate, "o-" if m != "random" else "o--", color=COLORS.get(m, None),
                label=f"{LABELS.get(m, m)} ({ok.mean():.0%})")
    ax.set_xlim(0, 1)
    ax.set_ylim(-0.03, 1.03)
    ax.set_xticks(edges)
    ax.set_xlabel("start difficulty (bins of 0.2)")
    ax.set_ylabel("goals scored (share of the starts)")
    ax.grid(color="0.9")
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title("BallShoot-v0: success against start difficulty", fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def _field(ax) -> None:
    t = BallShootTask
    ax.add_patch(Rectangle((-t.HALF_LENGTH, -t.HALF_WIDTH), 2 * t.HALF_LENGTH, 2 * t.HALF_WIDTH, fill=False,
                           color="0.4", lw=1))
    m = t.MOUTH_HALF_WIDTH
    ax.plot([t.GOAL_LINE_X, t.PANEL_X, t.PANEL_X, t.GOAL_LINE_X], [-m, -m, m, m], color="goldenrod", lw=2.5)
    ax.plot([t.GOAL_LINE_X] * 2, [-m, m], color="goldenrod", lw=1, ls=":")
    ax.set_aspect("equal")
    ax.set_xlim(-t.HALF_LENGTH - 0.2, t.PANEL_X + 0.2)
    ax.set_ylim(-t.HALF_WIDTH - 0.2, t.HALF_WIDTH + 0.2)


def paths_from_above(runs: Sequence[Dict[str, Any]], method: str, path: plots.PathLike = None, fps: float = 30.0):
    """The robot's and the ball's paths of ``runs`` (:func:`run_shot` records), one panel each."""
    fig, axes = plots.subplots(1, len(runs), figsize=(3.3 * len(runs), 2.9), squeeze=False)
    for ax, r in zip(axes[0], runs):
        _field(ax)
        robot, ball = r["robot_pose"], r["ball_world"]
        ax.plot(robot[:, 0], robot[:, 1], color="tab:blue", lw=1.2, label="robot")
        ax.plot(ball[:, 0], ball[:, 1], color="tab:orange", lw=1.2, label="ball")
        x, y, yaw = robot[0]
        ax.arrow(x, y, 0.3 * np.cos(yaw), 0.3 * np.sin(yaw), width=0.03, color="tab:blue")
        ax.plot(*ball[0], "o", color="tab:orange", ms=5)
        ax.plot(*ball[-1], "x", color="k", ms=5)
        outcome = {"goal": "goal", "out_of_field": "out of field", None: "time limit"}[r["end"]]
        ax.set_title(f"difficulty {r['difficulty']:.2f}: {outcome} ({r['frames'] / fps:.1f} s)", fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0][0].legend(fontsize=7, loc="lower left")
    fig.suptitle(f"paths from above, {LABELS.get(method, method)} (arrow: the robot's start; x: the ball's end)",
                 fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def shot_strip(run: Dict[str, Any], method: str, path: plots.PathLike = None, fps: float = 30.0):
    """The camera frames captured in ``run`` (a :func:`run_shot` record with ``images``), left to right."""
    frames = sorted(run["images"])
    fig, axes = plots.subplots(1, len(frames), figsize=(2.0 * len(frames), 2.1), squeeze=False)
    for ax, t in zip(axes[0], frames):
        ax.imshow(run["images"][t][..., :3])
        ax.set_title(f"t = {t / fps:.2f} s", fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
    outcome = "scores" if run["end"] == "goal" else f"ends: {run['end'] or 'time limit'}"
    fig.suptitle(f"the camera during one shot ({LABELS.get(method, method)}, difficulty "
                 f"{run['difficulty']:.2f}, {outcome})", fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def _save(fig, path: plots.PathLike):
    if path is not None:
        fig.savefig(Path(path), dpi=plots.DPI)
    return fig


def figure_method(agents: Dict[str, Any]) -> str:
    """The learner the paths and the strip show: annealed cvq if trained, else cvq."""
    return "cvq_annealed" if "cvq_annealed" in agents else "cvq"


def _strip_start(stats: List[Dict[str, Any]]) -> int:
    """The start of the strip: the hardest one scored (the easiest start when none was)."""
    scored = [i for i, s in enumerate(stats) if s["success"]]
    return max(scored, key=lambda i: stats[i]["difficulty"]) if scored else 0


def shoot_figures(args: Any, agents: Dict[str, Any], per_start: Dict[str, List[Dict[str, Any]]],
                  starts: List[Dict[str, Any]], setup: Any, out: Path,
                  strip_frames: int = 7) -> Dict[str, Path]:
    """The three figures written to ``out``; the paths and the strip re-run their starts
    (seeded, so as evaluated) with the analytic camera, the strip's frames rendered."""
    method = figure_method(agents)
    agent = agents[method]
    paths = {name: out / f for name, f in FIGURE_FILES.items()}
    success_by_difficulty(per_start, paths["success"])
    env = make_shoot_env("analytic")
    try:
        picks = sorted({int(round(sh * (len(starts) - 1))) for sh in PATH_SHARES})
        runs = [run_shot(env, agent, seed=starts[i]["seed"], difficulty=starts[i]["difficulty"],
                         frames=setup.eval_frames) for i in picks]
        paths_from_above(runs, method, paths["paths"], fps=setup.fps)
        k = _strip_start(per_start[method])
        s = starts[k]
        length = run_shot(env, agent, seed=s["seed"], difficulty=s["difficulty"], frames=setup.eval_frames)["frames"]
        capture = np.unique(np.linspace(0, length, strip_frames).round().astype(int)).tolist()
        shot = run_shot(env, agent, seed=s["seed"], difficulty=s["difficulty"], frames=setup.eval_frames,
                        capture=capture)
        shot_strip(shot, method, paths["strip"], fps=setup.fps)
    finally:
        env.close()
    return paths
