"""The study's results for people: the plain-text table, Markdown tables and ``study.png``."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Union

from cvq.paper.study.stats import STUDY_METRICS

__all__ = ["FIGURE_METRICS", "SHOOT_FIGURE_METRICS", "figure_metrics", "format_table", "format_markdown", "plot_study"]

FIGURE_METRICS = ("success_rate", "final_error_px", "jerk", "ball_lost_rate")
#: the shoot task's figure panels (it has no final error and no ball lost)
SHOOT_FIGURE_METRICS = ("success_rate", "success_hard_rate", "jerk", "out_of_field_rate")

_FORMATS = {"success_rate": "{:.0%}", "ball_lost_rate": "{:.0%}", "success_hard_rate": "{:.0%}",
            "out_of_field_rate": "{:.0%}", "final_error_px": "{:.1f}",
            "jerk": "{:.2e}", "time_to_goal_s": "{:.2f}", "sweeps": "{:.1f}"}


def _cell(key: str, v: Optional[float]) -> str:
    return "n/a" if v is None else _FORMATS.get(key, "{:.3g}").format(v)


def format_table(result: Dict[str, Any]) -> str:
    """The aggregated results of :func:`run_study` (or a study.json) as a plain-text table."""
    head = f"{'method':<14}{'metric':<16}{'mean':>10}{'std':>10}{'95% CI (t)':>22}{'min':>10}{'max':>10}{'n':>4}"
    lines = []
    for g in result["groups"]:
        title = g["label"] or "all runs"
        failed = f", {len(g['failed_seeds'])} failed" if g["failed_seeds"] else ""
        lines += [f"{title}: {len(g['seeds'])} seeds{failed}", head, "-" * len(head)]
        for method, metrics in g["methods"].items():
            for key, s in metrics.items():
                if s["n"] == 0 and all(v is None for v in s["values"]):  # another task's metric
                    continue
                ci = "n/a" if s["ci95"] is None else f"[{_cell(key, s['ci95'][0])}, {_cell(key, s['ci95'][1])}]"
                lines.append(f"{method:<14}{key:<16}{_cell(key, s['mean']):>10}{_cell(key, s['std']):>10}"
                             f"{ci:>22}{_cell(key, s['min']):>10}{_cell(key, s['max']):>10}{s['n']:>4}")
        lines.append("")
    return "\n".join(lines).rstrip()


def figure_metrics(result: Dict[str, Any]) -> Sequence[str]:
    """The metrics of the study's task that the figure and the Markdown tables show."""
    shoot = result.get("study", {}).get("set", {}).get("task") == "shoot"
    return SHOOT_FIGURE_METRICS if shoot else FIGURE_METRICS


def format_markdown(result: Dict[str, Any], metrics: Optional[Sequence[str]] = None) -> str:
    """The aggregated results as Markdown tables (a README's): one row per metric, one column per
    method, each cell ``mean [95% CI]``, one table per group."""
    metrics = figure_metrics(result) if metrics is None else metrics
    blocks = []
    for g in result["groups"]:
        methods = list(g["methods"])
        rows = [f"| metric ({len(g['seeds'])} seeds) | " + " | ".join(methods) + " |",
                "| --- |" + " --- |" * len(methods)]
        for key in metrics:
            cells = []
            for m in methods:
                st = g["methods"][m][key]
                ci = "" if st["ci95"] is None else f" [{_cell(key, st['ci95'][0])}, {_cell(key, st['ci95'][1])}]"
                cells.append(_cell(key, st["mean"]) + ci)
            rows.append(f"| {key} | " + " | ".join(cells) + " |")
        blocks.append((f"**{g['label']}**\n\n" if g["label"] else "") + "\n".join(rows))
    return "\n\n".join(blocks)


def plot_study(result: Dict[str, Any], path: Union[str, Path]) -> Path:
    """Per-seed points (small, spread sideways) and the mean with its 95% t interval, per method
    and group, for success, final error, jerk and ball lost."""
    from matplotlib.ticker import PercentFormatter

    from cvq.paper import plots

    groups = result["groups"]
    methods: List[str] = []
    for g in groups:
        methods.extend(m for m in g["methods"] if m not in methods)
    colors = {m: plots.COLORS.get(m, f"C{i + 2}") for i, m in enumerate(methods)}
    width = len(methods) + 1
    panel_w = max(3.2, 0.5 * len(groups) * width)
    fig, axes = plots.subplots(2, 2, figsize=(2 * panel_w, 7.4 + 0.4 * bool(groups[0]["label"])))
    for ax, key in zip(axes.ravel(), figure_metrics(result)):
        for gi, g in enumerate(groups):
            for mi, m in enumerate(methods):
                if m in g["methods"]:
                    _plot_cell(ax, gi * width + mi, g["methods"][m][key], colors[m])
            if g["label"]:
                ax.text(gi * width + (len(methods) - 1) / 2, -0.16, g["label"].replace(",", "\n"), ha="center",
                        va="top", fontsize=7, transform=ax.get_xaxis_transform())
        ax.set_xticks([gi * width + mi for gi in range(len(groups)) for mi in range(len(methods))])
        ax.set_xticklabels(methods * len(groups), fontsize=7, rotation=30)
        ax.set_xlim(-0.7, len(groups) * width - 1.3)
        ax.set_title(key.replace("_", " ").replace(" px", " (px)"))
        if STUDY_METRICS[key][1] == 1.0:
            ax.set_ylim(-0.04, 1.04)
            ax.yaxis.set_major_formatter(PercentFormatter(1.0))
        if key == "jerk":
            _log_scale(ax, [v for g in groups for m in g["methods"].values() for v in m[key]["values"]])
        ax.grid(axis="y", color="0.9")
    fig.suptitle(f"{len(result['study']['seeds'])} seeds: per-seed values and the mean with its 95% t interval",
                 fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path


def _log_scale(ax, values: List[Optional[float]]) -> None:
    """Log scale (jerks span decades between methods); symmetric-log when a value is exactly 0."""
    vals = [v for v in values if v is not None]
    if vals and min(vals) > 0:
        ax.set_yscale("log")
    else:
        ax.set_yscale("symlog", linthresh=1e-5)
        ax.set_ylim(bottom=0.0)


def _plot_cell(ax, x: float, stats: Dict[str, Any], color: str) -> None:
    vals = [v for v in stats["values"] if v is not None]
    if not vals:
        return
    n = len(vals)
    offsets = [0.3 * ((i + 0.5) / n - 0.5) for i in range(n)]  # spread evenly, no random jitter
    ax.plot([x - 0.18 + o for o in offsets], vals, "o", ms=3, color=color, alpha=0.5, mec="none")
    lo, hi = stats["ci95"] if stats["ci95"] is not None else (stats["mean"], stats["mean"])
    ax.errorbar([x + 0.18], [stats["mean"]], yerr=[[stats["mean"] - lo], [hi - stats["mean"]]],
                fmt="s", ms=5, color=color, capsize=3)
