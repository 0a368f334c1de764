"""The report of ``bench/classic.py``: the table, cvq's targets, the learning curves (return
against frames, :mod:`cvq.paper.curves`; the figure ``classic_curves.png``) and the cells not yet
run, from the JSON files alone (``python bench/classic.py --report``)."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from cvq.paper.curves import curve_table, plot_curves

from _common import CURVE_FRAMES, cell, load_results
from classic import _CVQ_REPORTED, METHODS, SEEDS, TASKS, Cell, plan_cells, skip_reason


def format_table(results: List[Dict[str, Any]]) -> str:
    order = list(METHODS)
    lines: List[str] = []
    for task in TASKS.values():
        rs = [r for r in results if r["task"] == task.env_id]
        if not rs:
            continue
        lines += [f"#### {task.env_id} (solved at {task.threshold:g})", "",
                  "| method | frames | seeds | return | seed means min / max | episode std | solved | "
                  "experience s | learning s |", "|---|---|---|---|---|---|---|---|---|"]
        keys = sorted({(r["method"], r["frames"]) for r in rs}, key=lambda k: (order.index(k[0]), k[1]))
        for m, f in keys:
            g = [r for r in rs if r["method"] == m and r["frames"] == f]
            means = [r["metrics"]["mean_return"] for r in g]
            lines.append(" | ".join([
                f"| {m}", f"{f // 1000}k", str(len(g)), cell(means, "{:.1f}"), f"{min(means):.1f} / {max(means):.1f}",
                cell([r["metrics"]["std_return"] for r in g], "{:.1f}"),
                f"{sum(x >= task.threshold for x in means)}/{len(g)}",
                cell([r["experience_s"] for r in g], "{:.1f}"), cell([r["learning_s"] for r in g], "{:.1f}")]) + " |")
        lines.append("")
    return "\n".join(lines)


def format_targets(results: List[Dict[str, Any]]) -> str:
    """Per task and cvq method: the smallest budget whose mean over seeds reaches the task's
    threshold, else the best mean reached (the targets of docs/classic.md)."""
    lines = ["| task | solved at | " + " | ".join(_CVQ_REPORTED) + " |", "|---|---|" + "---|" * len(_CVQ_REPORTED)]
    for task in TASKS.values():
        row = [task.env_id, f"{task.threshold:g}"]
        for m in _CVQ_REPORTED:
            by_frames: Dict[int, List[float]] = {}
            for r in results:
                if r["task"] == task.env_id and r["method"] == m:
                    by_frames.setdefault(r["frames"], []).append(r["metrics"]["mean_return"])
            means = {f: float(np.mean(v)) for f, v in sorted(by_frames.items())}
            hit = [f for f, v in means.items() if v >= task.threshold]
            if hit:
                row.append(f"reached at {hit[0] // 1000}k ({means[hit[0]]:.1f}, seeds: {len(by_frames[hit[0]])})")
            elif means:
                f = max(means, key=lambda k: means[k])
                row.append(f"best {means[f]:.1f} ({f // 1000}k, seeds: {len(by_frames[f])})")
            else:
                row.append("n/a")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def format_missing(results: List[Dict[str, Any]], plan: str) -> str:
    done = {(r["task"], r["method"], r["seed"], r["frames"]) for r in results}
    todo = [c for c in plan_cells(plan, list(TASKS), list(METHODS), list(SEEDS)) if c not in done]
    by: Dict[Tuple[str, Optional[str]], List[Cell]] = {}
    for c in todo:
        by.setdefault((c[1], skip_reason(c[1])), []).append(c)
    lines = [f"Cells of the `{plan}` plan without a result: {len(todo)}.", ""]
    for (m, why), cs in by.items():
        lines.append(f"* `{m}`: {len(cs)} cells ({why or 'not run yet: time'}); e.g. "
                     + ", ".join(f"{TASKS[t].slug} seed {s} {f // 1000}k" for t, _, s, f in cs[:3]))
    return "\n".join(lines)


def format_cpu(results: List[Dict[str, Any]]) -> str:
    """Learning CPU time (s, without the env's) of the online runs at each budget, mean over seeds."""
    by: Dict[Tuple[str, str, int], List[float]] = {}
    for r in results:
        if r.get("learning_cpu_s") is not None and r.get("curve"):
            by.setdefault((r["task"], r["method"], r["frames"]), []).append(r["learning_cpu_s"])
    lines = ["| task | method | frames | seeds | learning CPU s |", "|---|---|---|---|---|"]
    for (t, m, f), v in sorted(by.items()):
        lines.append(f"| {t} | {m} | {f // 1000}k | {len(v)} | {cell(v, '{:.1f}')} |")
    return "\n".join(lines)


def report(out: Path, plan: str = "default", figure: Optional[Path] = None) -> str:
    results = load_results(out / "runs")
    if not results:
        raise SystemExit(f"no results under {out / 'runs'}")
    dates = sorted(r["date"] for r in results)
    loads = [r["loadavg_start"][0] for r in results] + [r["loadavg_end"][0] for r in results]
    head = (f"Bench `bench/classic.py`, {len(results)} cells, {dates[0][:16]} to {dates[-1][:16]} UTC, "
            f"{results[0]['cpus']} shared cores (1-min load {min(loads):.1f}-{max(loads):.1f}); versions "
            f"{results[-1]['versions']}. return: mean over seeds of each seed's mean over 20 episodes, "
            f"± std over seeds; episode std: the std over a seed's 20 episodes, averaged.\n")
    thresholds = {t.env_id: t.threshold for t in TASKS.values()}
    curves_md = "\n".join(curve_table(results, thresholds, max(CURVE_FRAMES)))
    text = (head + "\n" + format_table(results) + "\nTargets (mean over the seeds run):\n\n"
            + format_targets(results) + "\n\nLearning curves (mean return over seeds, lowest / highest seed; "
            "offline methods: one fit per data set of that many frames):\n\n" + curves_md
            + "\nLearning CPU time of the online runs:\n\n" + format_cpu(results) + "\n\n"
            + format_missing(results, plan) + "\n")
    (out / "classic.md").write_text(text)
    for path in [out / "classic_curves.png"] + ([figure] if figure is not None else []):
        plot_curves(results, path, thresholds, max(CURVE_FRAMES))
    return text
