"""``docs/results.md``, generated from the JSON that the pipeline and the benches write::

    python -m cvq.paper.results                      # docs/metrics.json (+ docs/study.json, ... if there)
    python -m cvq.paper.results --metrics runs/reproduce/metrics.json --study runs/study/study.json \\
        --bench runs/peers.json --out docs/results.md

Inputs: ``metrics.json`` of ``cvq reproduce`` (one seed), ``study.json`` of ``cvq study`` (many
seeds, per group of settings) and the ``--json`` files of ``bench/peers.py`` and
``bench/classic.py`` (one record per task, method, budget and seed). Records with a learning
curve (``curve``) also give a table of return against frames (:mod:`cvq.paper.curves`) and a
figure beside the page (``<out stem>_curves.png``, one per bench). Every table gives the mean
over seeds ± the half-width of its 95% Student t interval (:func:`cvq.paper.study.mean_interval`),
and beside it the command, commit, versions and machine that produced it (``provenance``). A file
written before provenance was recorded says so instead of a guess.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

from cvq.paper.curves import curve_table, plot_curves
from cvq.paper.metrics import renamed_methods
from cvq.paper.provenance import reproduce_command, study_command
from cvq.paper.study.stats import STUDY_METRICS, mean_interval, methods_of, t_quantile

__all__ = ["DEFAULT_OUT", "DEFAULT_METRICS", "DEFAULT_STUDIES", "DEFAULT_BENCHES", "plus_minus",
           "provenance_lines", "metrics_section", "study_section", "bench_section", "has_curves",
           "curves_figure_name", "render", "write", "main"]

DEFAULT_OUT = Path("docs/results.md")
DEFAULT_METRICS = Path("docs/metrics.json")
DEFAULT_STUDIES = (Path("docs/study.json"), Path("docs/shoot_study.json"))
DEFAULT_BENCHES = (Path("docs/peers.json"), Path("docs/classic.json"))

#: metric -> (column title, format); the reproduction's and the study's rows, in this order
METRIC_COLUMNS: Dict[str, Tuple[str, str]] = {
    "success_rate": ("success", "{:.0%}"), "settling_rate": ("settling", "{:.0%}"),
    "ball_lost_rate": ("ball lost", "{:.0%}"), "time_to_goal_s": ("time to goal (s)", "{:.2f}"),
    "final_error_px": ("final error (px)", "{:.2f}"), "jerk": ("jerk", "{:.2e}"), "sweeps": ("sweeps", "{:.0f}")}
#: the shoot task's columns (docs/shoot.md)
SHOOT_COLUMNS: Dict[str, Tuple[str, str]] = {
    "success_rate": ("success", "{:.0%}"), "success_hard_rate": ("success, difficulty 0.8-1", "{:.0%}"),
    "out_of_field_rate": ("ball out of field", "{:.0%}"), "time_to_goal_s": ("time to score (s)", "{:.2f}"),
    "jerk": ("jerk", "{:.2e}"), "sweeps": ("sweeps", "{:.0f}")}


_CAMERAS = {"render": "rendered", "analytic": "analytic"}


def _fmt(value: Optional[float], fmt: str) -> str:
    return "n/a" if value is None else fmt.format(value)


def plus_minus(values: Sequence[Optional[float]], fmt: str = "{:.3g}") -> str:
    """``mean ± h (n)``: ``h`` the half-width of the 95% t interval of the mean of the values
    that exist; one value alone is itself with ``(n=1)``; none is ``n/a``."""
    vals = [float(v) for v in values if v is not None]
    if not vals:
        return "n/a"
    st = mean_interval(vals)
    if st["std"] is None:
        return f"{_fmt(st['mean'], fmt)} (n=1)"
    half = t_quantile(0.975, st["n"] - 1) * st["std"] / math.sqrt(st["n"])
    if fmt.endswith("%}"):  # a rate: the half-width in percentage points
        return f"{fmt.format(st['mean'])} ± {half * 100:.0f} pp (n={st['n']})"
    return f"{fmt.format(st['mean'])} ± {fmt.format(half)} (n={st['n']})"


def provenance_lines(prov: Optional[Dict[str, Any]], fallback_command: Optional[str] = None) -> List[str]:
    """The provenance of one table as Markdown list items; what a file does not record is said."""
    if not prov:
        lines = ["- provenance: not recorded (the file predates it)"]
        if fallback_command:
            lines.append(f"- command (rebuilt from its settings): `{fallback_command}`")
        return lines
    commit = prov.get("commit")
    commit_text = "not a git checkout" if commit is None else f"`{commit[:12]}`" + (
        " (with uncommitted changes)" if prov.get("dirty") else "")
    versions = ", ".join(f"{k} {v}" for k, v in prov.get("versions", {}).items() if v is not None)
    m = prov.get("machine", {})
    return [f"- command: `{prov.get('command') or fallback_command or 'not recorded'}`",
            f"- commit: {commit_text}", f"- versions: {versions or 'not recorded'}",
            f"- machine: {m.get('platform', '?')}, {m.get('cpus', '?')} CPUs"]


def _table(head: Sequence[str], rows: Sequence[Sequence[str]]) -> List[str]:
    return ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)] + ["| " + " | ".join(r) + " |"
                                                                         for r in rows]


def metrics_section(metrics: Dict[str, Any], source: str) -> List[str]:
    """The reproduction of one seed (``metrics.json``): one row per method. One seed has no
    interval over seeds: each cell is the run's value (a rate over its batch of starts)."""
    metrics = renamed_methods(metrics)
    cfg = metrics.get("config", {})
    methods = methods_of(metrics)
    starts = metrics[methods[0]].get("starts", "?") if methods else "?"
    lines = [f"## The reproduction, seed {cfg.get('seed', '?')} (`{source}`)", "",
             f"One run of `cvq reproduce`: {starts} seeded starts per method through the "
             f"{_CAMERAS.get(cfg.get('batch_camera'), cfg.get('batch_camera', '?'))} camera. One seed gives no "
             f"interval over seeds "
             f"(`cvq study` does, below).", ""]
    head = ["method"] + [METRIC_COLUMNS[k][0] for k in METRIC_COLUMNS]
    rows = [[m] + [_fmt(metrics[m].get(k), fmt) for k, (_, fmt) in METRIC_COLUMNS.items()] for m in methods]
    return lines + _table(head, rows) + [""] + provenance_lines(
        metrics.get("provenance"), reproduce_command(_as_set(cfg)) if cfg else None) + [""]


def _as_set(config: Dict[str, Any]) -> Dict[str, Any]:
    """A metrics.json's config with ``eval_frames`` back to None where it is the env's time
    limit (metrics.json keeps the resolved number; the command line leaves it out)."""
    import gymnasium as gym

    from cvq.envs import ENV_ID

    if config.get("eval_frames") == gym.spec(ENV_ID).max_episode_steps:
        return {**config, "eval_frames": None}
    return config


def study_section(study: Dict[str, Any], source: str) -> List[str]:
    """A study (``study.json``): per group, one row per method, mean ± t half-width over seeds."""
    described = study.get("study", {})
    seeds = described.get("seeds", [])
    shoot = described.get("set", {}).get("task") == "shoot"
    columns = SHOOT_COLUMNS if shoot else METRIC_COLUMNS
    title = "The shoot task (docs/shoot.md): a study" if shoot else "A study"
    lines = [f"## {title} over {len(seeds)} seeds (`{source}`, status {study.get('status', '?')})", ""]
    for g in study.get("groups", []):
        methods = renamed_methods(g.get("methods", {}))
        failed = f", {len(g['failed_seeds'])} failed" if g.get("failed_seeds") else ""
        lines += [f"**{g['label'] or 'default settings'}**: {len(g.get('seeds', []))} seeds{failed}", ""]
        keys = [k for k in columns if k in STUDY_METRICS]
        head = ["method"] + [columns[k][0] for k in keys]
        rows = [[m] + [plus_minus(methods[m][k]["values"], columns[k][1]) if k in methods[m] else "n/a"
                       for k in keys] for m in methods]
        lines += _table(head, rows) + [""]
    fallback = study_command(described) if described else None
    return lines + provenance_lines(study.get("provenance"), fallback) + [""]


def _number_keys(records: Sequence[Dict[str, Any]]) -> List[str]:
    keys: List[str] = []
    for r in records:
        for k, v in r.get("metrics", {}).items():
            if isinstance(v, (int, float)) and not isinstance(v, bool) and k not in keys and k != "episodes":
                keys.append(k)
    return keys


#: the learning curves' last frame in results.md (the classic suite's protocol ends at 100k)
CURVE_MAX_FRAMES = 100_000


def has_curves(bench: Dict[str, Any]) -> bool:
    return any(r.get("curve") for r in bench.get("records", []))


def bench_section(bench: Dict[str, Any], source: str, figure: Optional[str] = None) -> List[str]:
    """A bench's ``--json`` file: per task, one row per method and budget, every numeric metric
    (and the wall time) as mean ± t half-width over seeds; then, if records have learning curves,
    return against frames (``figure``: the file name of their figure, linked)."""
    records = bench.get("records", [])
    lines = [f"## `{bench.get('bench', 'bench')}`: {len(records)} records (`{source}`)", ""]
    tasks: List[str] = []
    for r in records:
        if r["task"] not in tasks:
            tasks.append(r["task"])
    for task in tasks:
        rs = [r for r in records if r["task"] == task]
        keys = _number_keys(rs)
        cells: Dict[Tuple[str, int], List[Dict[str, Any]]] = {}
        for r in rs:
            cells.setdefault((r["method"], int(r["frames"])), []).append(r)
        head = ["method", "frames"] + keys + ["experience + learning s"]
        rows = []
        for (method, frames), group in cells.items():
            wall = [r["experience_s"] + r["learning_s"] for r in group if "experience_s" in r and "learning_s" in r]
            rows.append([method, f"{frames:,}"] + [plus_minus([r["metrics"].get(k) for r in group]) for k in keys]
                        + [plus_minus(wall, "{:.1f}")])
        lines += [f"### {task}", ""] + _table(head, rows) + [""]
    if has_curves(bench):
        lines += ["### Learning curves", "",
                  f"Mean return over seeds at each checkpoint (lowest / highest seed), up to "
                  f"{CURVE_MAX_FRAMES:,} frames; an offline method gives one point per data set.", ""]
        lines += curve_table(records, max_frames=CURVE_MAX_FRAMES)
        if figure is not None:
            lines += [f"![return against frames, mean over seeds, band from the lowest to the highest seed]({figure})", ""]
    return lines + provenance_lines(bench.get("provenance")) + [""]


def _load(path: Path) -> Dict[str, Any]:
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError) as e:
        raise ValueError(f"{path}: cannot read it as JSON ({e})") from None


def curves_figure_name(out: Path, bench: Path) -> str:
    """The file name (beside ``out``) of the learning curves' figure of the bench file ``bench``."""
    return f"{Path(out).stem}_{Path(bench).stem}_curves.png"


def render(metrics: Optional[Path] = DEFAULT_METRICS, studies: Sequence[Path] = DEFAULT_STUDIES,
           benches: Sequence[Path] = DEFAULT_BENCHES, figures: Optional[Dict[str, str]] = None) -> str:
    """The text of results.md from the files that exist among those given; a missing one is
    named in the text, never filled in. ``figures`` maps a bench path to its curves' figure name."""
    lines = ["# Results", "",
             "Generated by `python -m cvq.paper.results` from the JSON files named below; do not edit "
             "by hand. `±` is the half-width of the 95% Student t interval of the mean over seeds "
             "(`n` seeds); the interval in `study.json` is the same one, clipped to each metric's range.", ""]
    missing: List[str] = []
    if metrics is not None:
        if Path(metrics).is_file():
            lines += metrics_section(_load(metrics), str(metrics))
        else:
            missing.append(f"`{metrics}` (write it with `cvq reproduce`)")
    for path in studies:
        if Path(path).is_file():
            lines += study_section(_load(path), str(path))
        else:
            missing.append(f"`{path}` (write it with `cvq study --seeds 0-19`, then copy `study.json` there)")
    for path in benches:
        if Path(path).is_file():
            lines += bench_section(_load(path), str(path), (figures or {}).get(str(path)))
        else:
            missing.append(f"`{path}` (write it with the bench's `--json {path}`)")
    if missing:
        lines += ["## Not generated", "", "These inputs do not exist, so this page has no table for them:", ""]
        lines += [f"- {m}" for m in missing] + [""]
    return "\n".join(lines).rstrip() + "\n"


def write(out: Path = DEFAULT_OUT, **kw: Any) -> Path:
    """Write :func:`render`'s text to ``out``; return the path."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    figures: Dict[str, str] = {}
    for path in kw.get("benches", DEFAULT_BENCHES):
        if Path(path).is_file():
            bench = _load(path)
            if has_curves(bench):
                figures[str(path)] = curves_figure_name(out, path)
                plot_curves(bench["records"], out.parent / figures[str(path)], max_frames=CURVE_MAX_FRAMES,
                            title=f"{bench.get('bench', 'bench')}: return against frames\n"
                                  f"mean over seeds, band from the lowest to the highest seed")
    out.write_text(render(**kw, figures=figures))
    return out


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="python -m cvq.paper.results", description=__doc__.splitlines()[0])
    p.add_argument("--metrics", type=Path, default=DEFAULT_METRICS, help="metrics.json of cvq reproduce")
    p.add_argument("--study", type=Path, action="append", default=None, help="a study.json (repeatable)")
    p.add_argument("--bench", type=Path, action="append", default=None,
                   help="a --json file of bench/peers.py or bench/classic.py (repeatable)")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="the Markdown file to write")
    a = p.parse_args(argv)
    try:
        path = write(a.out, metrics=a.metrics, studies=a.study if a.study is not None else DEFAULT_STUDIES,
                     benches=a.bench if a.bench is not None else DEFAULT_BENCHES)
    except ValueError as e:
        print(f"cvq.paper.results: error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
