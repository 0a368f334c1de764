"""Learning curves from a bench's records: return against frames, mean and spread over seeds.

A record (one JSON of ``bench/classic.py``) of an online method holds ``"curve": [[frames,
mean_return], ...]``, the bench's evaluation at fixed frames of one run. Per (task, method,
seed) the record with the largest budget gives the curve (its checkpoints include the smaller
budgets'). A method without curves (offline learners, one fit per data set) gives one point per
budget: its return at the frames of data it learned from. :func:`curve_table` and
:func:`frames_to_threshold` are the text forms, :func:`plot_curves` the figure (one panel per
task, the mean over seeds with a band from the lowest to the highest seed).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

__all__ = ["Series", "curves", "curve_table", "frames_to_threshold", "plot_curves"]

#: (frames, per-seed returns at those frames) of one (task, method); ``online``: from curves
Series = Dict[str, Any]


def _per_seed(records: Sequence[Mapping[str, Any]], max_frames: Optional[int]) -> Dict[Tuple[str, str], Dict[int, Dict[int, float]]]:
    out: Dict[Tuple[str, str], Dict[int, Dict[int, float]]] = {}
    best: Dict[Tuple[str, str, int], int] = {}
    for r in records:
        ret = r.get("metrics", {}).get("mean_return")
        if r.get("curve") is None and ret is None:
            continue
        key, seed, frames = (r["task"], r["method"]), int(r["seed"]), int(r["frames"])
        seeds = out.setdefault(key, {})
        if r.get("curve"):
            if frames < best.get((*key, seed), -1):
                continue
            best[(*key, seed)] = frames
            seeds[seed] = {int(f): float(v) for f, v in r["curve"]}
        elif (*key, seed) not in best:
            seeds.setdefault(seed, {})[frames] = float(ret)
    if max_frames is not None:
        for seeds in out.values():
            for s in seeds:
                seeds[s] = {f: v for f, v in seeds[s].items() if f <= max_frames}
    return out


def curves(records: Sequence[Mapping[str, Any]], max_frames: Optional[int] = None) -> Dict[Tuple[str, str], Series]:
    """Per (task, method): ``frames`` (the checkpoints every seed has), ``returns`` (seeds x
    frames), ``seeds`` and ``online`` (whether the points are one run's curve)."""
    online = {(r["task"], r["method"]) for r in records if r.get("curve")}
    out: Dict[Tuple[str, str], Series] = {}
    for key, seeds in _per_seed(records, max_frames).items():
        seeds = {s: v for s, v in seeds.items() if v}
        if not seeds:
            continue
        frames = sorted(set.intersection(*(set(v) for v in seeds.values())))
        if not frames:
            continue
        order = sorted(seeds)
        out[key] = {"frames": frames, "seeds": order, "online": key in online,
                    "returns": np.array([[seeds[s][f] for f in frames] for s in order])}
    return out


def frames_to_threshold(series: Series, threshold: float) -> List[Optional[int]]:
    """Per seed, the first checkpoint whose return is at or above ``threshold`` (None: never)."""
    hits: List[Optional[int]] = []
    for row in series["returns"]:
        at = [f for f, v in zip(series["frames"], row) if v >= threshold]
        hits.append(at[0] if at else None)
    return hits


def _k(frames: int) -> str:
    return f"{frames / 1000:g}k"


def curve_table(records: Sequence[Mapping[str, Any]], thresholds: Optional[Mapping[str, float]] = None,
                max_frames: Optional[int] = None) -> List[str]:
    """Markdown: per task, one row per method with the mean return over seeds (lowest / highest
    seed) at each checkpoint, and with ``thresholds`` the frames each seed needed."""
    cs = curves(records, max_frames)
    lines: List[str] = []
    for task in dict.fromkeys(t for t, _ in cs):
        keys = [k for k in cs if k[0] == task]
        cols = sorted({f for k in keys for f in cs[k]["frames"]})
        thr = None if thresholds is None else thresholds.get(task)
        head = ["method", "seeds"] + [_k(f) for f in cols] + ([f"frames to {thr:g}, per seed"] if thr is not None else [])
        lines += [f"#### {task}", "", "| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
        for k in keys:
            s = cs[k]
            row = [k[1] + ("" if s["online"] else " (offline)"), str(len(s["seeds"]))]
            for f in cols:
                if f in s["frames"]:
                    v = s["returns"][:, s["frames"].index(f)]
                    row.append(f"{v.mean():.1f}" + (f" ({v.min():.0f} / {v.max():.0f})" if len(v) > 1 else ""))
                else:
                    row.append("")
            if thr is not None:
                row.append(", ".join("never" if h is None else _k(h) for h in frames_to_threshold(s, thr)))
            lines.append("| " + " | ".join(row) + " |")
        lines.append("")
    return lines


def plot_curves(records: Sequence[Mapping[str, Any]], path: Optional[Union[str, Path]] = None,
                thresholds: Optional[Mapping[str, float]] = None, max_frames: Optional[int] = None,
                title: str = "return against frames\nmean over seeds, band from the lowest to the highest seed"):
    """One panel per task: every method's mean return over seeds against frames, with a band
    from the lowest to the highest seed (online methods solid, offline ones dashed, one point
    per budget); the task's threshold dotted. Returns the figure; writes it as a PNG to ``path``."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import FuncFormatter

    cs = curves(records, max_frames)
    tasks = list(dict.fromkeys(t for t, _ in cs))
    cols = min(3, max(1, len(tasks)))
    rows = (len(tasks) + cols - 1) // cols
    fig = Figure(figsize=(5.2 * cols, 3.6 * rows))
    methods = list(dict.fromkeys(m for _, m in cs))
    colors = {m: f"C{i % 10}" for i, m in enumerate(methods)}
    for i, task in enumerate(tasks):
        ax = fig.add_subplot(rows, cols, i + 1)
        for (t, m), s in cs.items():
            if t != task:
                continue
            f, r = np.asarray(s["frames"]), s["returns"]
            ls = "-" if s["online"] else "--"
            ax.plot(f, r.mean(axis=0), ls, marker="o", ms=3, color=colors[m], label=f"{m} ({len(s['seeds'])})")
            if len(r) > 1:
                ax.fill_between(f, r.min(axis=0), r.max(axis=0), color=colors[m], alpha=0.15)
        if thresholds is not None and task in thresholds:
            ax.axhline(thresholds[task], color="k", ls=":", lw=1)
        ax.set_title(task, fontsize=9)
        ax.set_xlabel("frames of experience", fontsize=8)
        ax.set_ylabel("mean return (20 episodes)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: _k(int(x))))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="best")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=100)
    return fig
