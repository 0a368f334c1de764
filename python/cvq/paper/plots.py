"""Figures 5-9 of the paper, and the grid that :meth:`cvq.Agent.refine` made.

Every function draws on a new ``matplotlib.figure.Figure`` (not pyplot's: no global state, no
backend chosen, nothing to close) and returns it, so a notebook shows it inline; given a
``path``, it also writes the figure there as a PNG (110 dpi), which is what ``cvq reproduce`` does.
"""
from __future__ import annotations

import io
from pathlib import Path
from typing import Any, Dict, Optional, Tuple, Union

import numpy as np

import matplotlib.colors
from matplotlib.figure import Figure

from cvq.envs import GOAL, IMAGE_SIZE
from cvq.paper.evaluation import jerk

__all__ = ["centroid_distribution", "action_distribution", "step_response_error", "motor_commands",
           "chase_strip", "refined_grid", "agent_label"]

W, H = IMAGE_SIZE
COLORS = {"cvq": "tab:blue", "tabular": "tab:red", "cvq_annealed": "tab:green", "cvq_refined": "tab:purple"}
LABELS = {"cvq": "continuous valued Q-learning", "tabular": "standard Q-learning",
          "cvq_annealed": "cvq, annealed replay", "cvq_refined": "cvq, refined state grid (Agent.refine)"}


def _shape(grid) -> str:
    """A grid's shape as the titles write it, e.g. ``9 x 9``."""
    return " x ".join(str(n) for n in grid.shape)


def _grid_lines(ax, grid) -> None:
    pts = grid.points
    for p in pts[0]:
        ax.axvline(p, color="0.6", lw=0.6, zorder=2)
    for p in pts[1]:
        ax.axhline(p, color="0.6", lw=0.6, zorder=2)


PathLike = Union[str, Path, None]
DPI = 110


class PlotFigure(Figure):
    """A Figure that shows itself as a PNG in a notebook (``_repr_png_``), whatever the backend."""

    def _repr_png_(self) -> bytes:
        buf = io.BytesIO()
        self.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
        return buf.getvalue()


def subplots(*args: Any, figsize: Tuple[float, float], **kw: Any) -> Tuple[Figure, Any]:
    """``plt.subplots`` without pyplot: a new Figure and its axes."""
    fig = PlotFigure(figsize=figsize)
    return fig, fig.subplots(*args, **kw)


def _save(fig: Figure, path: PathLike) -> Figure:
    if path is not None:
        fig.savefig(Path(path), dpi=DPI, bbox_inches="tight")
    return fig


def _centroid_axes(data, state_grid, size=(5.6, 4.6)):
    """Figure 5's axes: the start centroids of the data as a histogram, the grid, the goal."""
    fig, ax = subplots(figsize=size)
    x = data.x
    h = ax.hist2d(x[:, 0], x[:, 1], bins=[64, 55], range=[[0, W], [0, H]], cmap="Blues",
                  norm=matplotlib.colors.LogNorm(), zorder=1)
    fig.colorbar(h[3], ax=ax, label="experiences per 4 x 4 px")
    _grid_lines(ax, state_grid)
    ax.plot([GOAL[0]], [GOAL[1]], marker="+", color="k", ms=12, mew=2,
            label=f"goal ({GOAL[0]:.0f}, {GOAL[1]:.0f})")
    ax.set_xlim(0, W)
    ax.set_ylim(H, 0)
    ax.set_aspect("equal")
    ax.set_xlabel("centroid x [px]")
    ax.set_ylabel("centroid y [px]")
    return fig, ax


def centroid_distribution(data, state_grid, path: PathLike = None) -> Figure:
    """Figure 5: where the ball's centroid was at the start of each experience."""
    fig, ax = _centroid_axes(data, state_grid)
    ax.set_title(f"Fig. 5: ball centroid in the data ({len(data)} experiences)\n"
                 f"lines: the {_shape(state_grid)} representative states", fontsize=9)
    ax.legend(loc="lower right", fontsize=8)
    return _save(fig, path)


def refined_grid(data, refine_history: Dict[str, Any], path: PathLike = None) -> Figure:
    """The refined state grid over figure 5's data: where each round inserted breakpoints,
    and why (the spike, a vertex whose greedy action differs from both neighbours', or the
    discontinuous edge, a pair of neighbours whose greedy actions differ, that asked for it).

    ``refine_history``: ``Agent.refine``'s ``history["refine"]`` (grids as breakpoint lists).
    """
    from cvq._core import Grid

    grids = [Grid.from_points(g) for g in refine_history["grids"]]
    fig, ax = _centroid_axes(data, grids[0], size=(6.4, 5.2))
    styles = [("-", "solid"), ("--", "dashed"), (":", "dotted")]  # round 1, 2, 3 and later
    for r, (grid, report) in enumerate(zip(grids, refine_history["rounds"])):
        verts = grid.vertices
        ls = styles[min(r, len(styles) - 1)][0]
        for ins in report["insertions"]:
            colour = "tab:orange" if ins["cause"] == "spike" else "tab:purple"
            line = ax.axvline if ins["axis"] == 0 else ax.axhline
            line(ins["position"], color=colour, lw=1.1, ls=ls, zorder=3)
            if ins["cause"] == "spike":
                ax.plot(*verts[ins["vertex"]], marker="o", mfc="none", mec="tab:orange", ms=9, mew=1.5,
                        zorder=4)
            else:
                a, b = verts[ins["lower"]], verts[ins["upper"]]
                ax.plot([a[0], b[0]], [a[1], b[1]], color="tab:purple", lw=2.5, zorder=4)
    causes = {ins["cause"] for report in refine_history["rounds"] for ins in report["insertions"]}
    if "spike" in causes:
        ax.plot([], [], color="tab:orange", marker="o", mfc="none", label="spike and its box")
    if "edge" in causes:
        ax.plot([], [], color="tab:purple", lw=2.5, label="discontinuous edge and its breakpoint")
    ax.legend(loc="lower right", fontsize=7)
    shape = lambda g: " x ".join(str(len(p)) for p in g)  # noqa: E731
    rounds = ", ".join(f"round {r + 1} {styles[min(r, len(styles) - 1)][1]}"
                       for r in range(len(refine_history["rounds"])))
    ax.set_title(f"Refined state grid ({shape(refine_history['grids'][-1])}) over Fig. 5's data\n"
                 f"grey: the starting {shape(refine_history['grids'][0])}; {rounds}", fontsize=9)
    return _save(fig, path)


def action_distribution(data, action_grid, path: PathLike = None) -> Figure:
    """Figure 6: the (left, right) torques of the experiences."""
    fig, ax = subplots(figsize=(5.4, 4.6))
    u = data.u
    h = ax.hist2d(u[:, 0], u[:, 1], bins=20, range=[[-1, 1], [-1, 1]], cmap="Greens", zorder=1)
    fig.colorbar(h[3], ax=ax, label="experiences per bin")
    _grid_lines(ax, action_grid)
    ax.set_xlim(-1.05, 1.05)
    ax.set_ylim(-1.05, 1.05)
    ax.set_aspect("equal")
    ax.set_xlabel("left wheel torque")
    ax.set_ylabel("right wheel torque")
    ax.set_title(f"Fig. 6: actions in the data\nlines: the {_shape(action_grid)} representative actions", fontsize=9)
    return _save(fig, path)


def _time(n: int, fps: float) -> np.ndarray:
    return np.arange(n) / fps


def agent_label(agent: Any) -> str:
    """What a trained :class:`cvq.Agent` is, from its own method and history: its learner's
    label, and "refined grid" / "annealed replay" when :meth:`~cvq.Agent.refine` /
    :meth:`~cvq.Agent.anneal` made it. A step-response dict keyed by these labels is drawn
    with them."""
    label = LABELS.get(agent.method, agent.method)
    extras = [what for key, what in (("refine", "refined grid"), ("anneal", "annealed replay"))
              if key in agent.history]
    return f"{label}, {' and '.join(extras)}" if extras else label


def _panels(step: Dict[str, Any], height: float):
    """One panel per method, stacked: (figure, [(axis, "(a) label", method), ...])."""
    fig, axes = subplots(len(step), 1, figsize=(7, height * len(step) / 2), sharex=True,
                             sharey=True, squeeze=False)
    names = [f"({chr(ord('a') + k)}) {LABELS.get(m, m)}" for k, m in enumerate(step)]
    return fig, list(zip(axes[:, 0], names, step))


def step_response_error(step: Dict[str, Dict[str, Any]], goal_tolerance: float, path: PathLike = None, *, fps: float) -> Figure:
    """Figure 7: centroid error (x and y, px) over time, one panel per method."""
    fig, panels = _panels(step, 5.5)
    for ax, name, method in panels:
        r = step[method]
        c = r["centroid"]
        t = _time(len(c), fps)
        ax.plot(t, c[:, 0] - GOAL[0], color="tab:blue", lw=1.4, label="x error")
        ax.plot(t, c[:, 1] - GOAL[1], color="tab:orange", lw=1.4, label="y error")
        ax.plot(t, r["error"], color="k", lw=0.8, ls="--", label="distance")
        ax.axhspan(-goal_tolerance, goal_tolerance, color="tab:green", alpha=0.12, label="goal tolerance")
        ax.axhline(0, color="0.5", lw=0.6)
        status = []
        if r["first_goal"] is not None:
            ax.axvline(r["first_goal"] / fps, color="tab:green", lw=1, ls=":")
            status.append(f"goal at {r['first_goal'] / fps:.2f} s")
        if r["lost_at"] is not None:
            ax.axvline(r["lost_at"] / fps, color="tab:red", lw=1.5)
            status.append(f"ball lost at {r['lost_at'] / fps:.2f} s")
        ax.set_title(name + (f": {', '.join(status)}" if status else ": goal not reached"), fontsize=9)
        ax.set_ylabel("centroid error [px]")
        ax.grid(alpha=0.3)
    panels[0][0].legend(fontsize=7, ncol=4, loc="upper right")
    panels[-1][0].set_xlabel(f"time [s] (1 frame = 1/{fps:g} s)")
    first = next(iter(step.values()))
    fig.suptitle(f"Fig. 7: step responses, ball {first['distance']:.0f} m away "
                 f"at {first['bearing']:.0f} deg (rendered camera)", fontsize=10)
    return _save(fig, path)


def motor_commands(step: Dict[str, Dict[str, Any]], path: PathLike = None, *, fps: float) -> Figure:
    """Figure 8: left and right motor commands of the step responses, one panel per method."""
    fig, panels = _panels(step, 5.2)
    for ax, name, method in panels:
        u = step[method]["action"]
        t = _time(len(u), fps)
        ax.step(t, u[:, 0], where="post", color="tab:blue", lw=1.2, label="left wheel")
        ax.step(t, u[:, 1], where="post", color="tab:red", lw=1.2, ls="--", label="right wheel")
        ax.set_title(f"{name}: jerk {jerk(u):.4f}", fontsize=9)
        ax.set_ylabel("motor command")
        ax.set_ylim(-1.1, 1.1)
        ax.grid(alpha=0.3)
    panels[0][0].legend(fontsize=8, loc="lower right")
    panels[-1][0].set_xlabel(f"time [s] (1 frame = 1/{fps:g} s)")
    fig.suptitle("Fig. 8: motor commands (torque fraction) of the step responses", fontsize=10)
    return _save(fig, path)


def chase_strip(run: Dict[str, Any], path: PathLike = None, *, fps: float, push_frame: Optional[int] = None) -> Figure:
    """Figure 9: the robot's camera (top row) and a third-person view (middle row) at a few
    frames of a run in which the ball is pushed from one side to the other, and the paths of
    robot and ball seen from above (bottom)."""
    frames = sorted(run["images"])
    has_third = any("third" in run["images"][t] for t in frames)
    has_paths = run.get("robot_pose") is not None and run.get("ball_world") is not None
    n = max(len(frames), 1)
    rows = 1 + int(has_third)
    heights = [1.0] * rows + ([2.2] if has_paths else [])
    fig = PlotFigure(figsize=(1.75 * n, 1.6 * rows + (3.2 if has_paths else 0) + 0.5))
    gs = fig.add_gridspec(len(heights), n, height_ratios=heights, hspace=0.25, wspace=0.05)
    for k, t in enumerate(frames):
        shot = run["images"][t]
        ax = fig.add_subplot(gs[0, k])
        ax.imshow(shot["camera"])
        pushed = push_frame is not None and t >= push_frame and (k == 0 or frames[k - 1] < push_frame)
        ax.set_title(f"t={t / fps:.1f} s" + (" (pushed)" if pushed else ""), fontsize=7)
        ax.axis("off")
        if has_third:
            ax3 = fig.add_subplot(gs[1, k])
            ax3.imshow(shot.get("third", np.zeros((2, 2, 3), np.uint8)))
            ax3.axis("off")
    if has_paths:
        ax = fig.add_subplot(gs[-1, :])
        pose, ball = run["robot_pose"], run["ball_world"]
        # world x forward at the start -> plot upwards; world y (left) -> plot to the left
        ax.plot(-pose[:, 1], pose[:, 0], color="tab:blue", lw=1.5, label="robot")
        ax.plot(-ball[:, 1], ball[:, 0], color="tab:orange", lw=1.5, label="ball")
        if push_frame is not None and push_frame < len(ball):
            ax.plot(-ball[push_frame, 1], ball[push_frame, 0], "k^", ms=6, label="push")
        last = None
        for k, t in enumerate(frames):
            if t < len(pose):
                ax.plot(-pose[t, 1], pose[t, 0], "o", color="tab:blue", ms=3)
                ax.plot(-ball[t, 1], ball[t, 0], "o", color="tab:orange", ms=3)
                pt = np.array([-ball[t, 1], ball[t, 0]])
                if last is None or np.hypot(*(pt - last)) > 0.12:
                    ax.annotate(f"{t / fps:.1f} s", tuple(pt), fontsize=6, xytext=(3, 3),
                                textcoords="offset points")
                    last = pt
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("to the right of the start pose [m]")
        ax.set_ylabel("ahead [m]")
        ax.legend(fontsize=7, loc="lower right")
        ax.grid(alpha=0.3)
    title = "Fig. 9: continuous valued Q-learning chasing a ball"
    if push_frame is not None:
        title += f" pushed to the right at t={push_frame / fps:.1f} s"
    if run["lost_at"] is not None:
        title += f" (ball lost at t={run['lost_at'] / fps:.1f} s)"
    sub = "top: robot camera" + ("; middle: third-person view" if has_third else "") + \
        ("; bottom: paths from above" if has_paths else "")
    fig.suptitle(title + "\n" + sub, fontsize=8)
    return _save(fig, path)
