"""Issue 15's research: which collection and which enhanced learner make ``cvq_refined`` settle
on the goal, seed by seed (tune on seeds >= 100 only; docs/refinement.md, "Round 2").

For every seed and collection setting (``collect_goal``, ``explore``, ... : any ``Args``
fields of the collection) the data set of ``cvq reproduce`` is collected once and cached under
``--cache/<collection>/seed<N>``; ``cvq`` and ``tabular`` are trained on it as ``cvq reproduce``
does, and ``cvq_refined`` once per variant (a dict of ``Args`` overrides: ``refine_*`` and the
other settings of the enhanced method), all on that same data set. Each agent is evaluated with
the protocol of ``cvq reproduce`` (``cvq.paper.evaluation``: the 50 seeded starts, ball 3 m
away, the env's 400-frame runs) through the analytic batch camera. Every summary is cached
next to the data set (a file per method and variant), so re-running adds only what is new.

Seeds run in ``--procs`` processes (one seed each at a time). Prints one line per seed and
method, then per variant the means and how many seeds meet each target of issue 15.

    nice -n 5 python bench/goal_study.py --seeds 0-19                  # the frozen defaults
    nice -n 5 python bench/goal_study.py --seeds 100-105 \
        --collect '{"collect_goal": "continue", "explore": "representative", "collect_goal_starts": 0.2}'
    nice -n 5 python bench/goal_study.py --seeds 100-111 --variants '[{}, {"refine_rounds": 3}]'
"""
from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing as mp
import os
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable, Dict, List, Tuple

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from refine_study import data_and_setup, seeds_of  # noqa: E402  (the cached collection of bench/)

from cvq.paper.evaluation import evaluate_batch, summarize  # noqa: E402
from cvq.paper.experiment import Args, batch_starts, goal_vertex_report, make_agent, train  # noqa: E402

#: issue 15's targets per seed (and for the mean where the issue gives one)
TARGETS = {"success_min": 0.90, "success_mean": 0.97, "error_max": 8.0, "error_mean": 5.0,
           "lost_max": 0.01, "jerk_ratio": 0.1, "settling": 0.95}


def key_of(setting: Dict[str, Any]) -> str:
    """A short, stable name for a dict of settings (the cache's folder and file names)."""
    if not setting:
        return "default"
    text = json.dumps(setting, sort_keys=True)
    return "-".join(f"{k}={v}" for k, v in sorted(setting.items()))[:60] + "-" + hashlib.sha1(
        text.encode()).hexdigest()[:6]


def evaluate(args: Args, setup, path: Path) -> Dict[str, Any]:
    starts = batch_starts(args, setup.max_bearing)
    runs = evaluate_batch(path, starts, camera="analytic", goal_tolerance=args.goal_tolerance,
                          frames=setup.eval_frames, workers=1, progress=False)
    return summarize(runs)


def method_summary(args: Args, setup, data, out: Path, name: str, method: str) -> Dict[str, Any]:
    """Train ``method`` with ``args`` on ``data`` (unless its summary is cached) and evaluate it."""
    cached = out / f"summary_{name}.json"
    if cached.exists():
        return json.loads(cached.read_text())
    agent = make_agent(setup, method, args)
    train(agent, data, args, refined=(method == "cvq_refined"))
    path = agent.save(out / f"agent_{name}.npz")
    m = evaluate(args, setup, path)
    m["goal_vertex"] = goal_vertex_report(agent)
    m["grid"] = list(agent.state_grid.shape)
    cached.write_text(json.dumps(m, default=float))
    return m


def one_seed(job: Tuple[int, Dict[str, Any], List[Dict[str, Any]], str]) -> Dict[str, Any]:
    seed, collection, variants, cache = job
    out = Path(cache) / key_of(collection) / f"seed{seed}"
    out.mkdir(parents=True, exist_ok=True)
    args = replace(Args(), seed=seed, out=str(out), progress=False, workers=1, batch_camera="analytic",
                   **collection)
    data, setup = data_and_setup(args, out)
    res = {"seed": seed, "collection": collection, "size": len(data),
           "cvq": method_summary(args, setup, data, out, "cvq", "cvq"),
           "tabular": method_summary(args, setup, data, out, "tabular", "tabular"), "variants": []}
    for v in variants:
        res["variants"].append(method_summary(replace(args, **v), setup, data, out,
                                              f"cvq_refined_{key_of(v)}", "cvq_refined"))
    return res


def line(seed: int, name: str, m: Dict[str, Any], tab_jerk: float) -> str:
    err = "n/a" if m["final_error_px"] is None else f"{m['final_error_px']:5.1f}"
    g = m["goal_vertex"]
    return (f"{seed:4d} {name:<14} succ {m['success_rate']:4.0%} settle {m['settling_rate']:4.0%} "
            f"err {err} lost {m['ball_lost_rate']:4.0%} jerk/tab {m['jerk'] / tab_jerk:.3f} "
            f"grid {m['grid']} goal action {np.round(g['best_action'], 2).tolist()} gap {g['best_minus_second']:.3g}")


def verdict(rows: List[Dict[str, Any]], tabs: List[Dict[str, Any]]) -> str:
    succ = [m["success_rate"] for m in rows]
    err = [m["final_error_px"] if m["final_error_px"] is not None else np.inf for m in rows]
    lost = [m["ball_lost_rate"] for m in rows]
    settle = [m["settling_rate"] for m in rows]
    jr = [m["jerk"] / t["jerk"] for m, t in zip(rows, tabs)]
    n = len(rows)
    return (f"success mean {np.mean(succ):.1%} min {min(succ):.0%} (seeds >= 90%: {sum(s >= 0.9 for s in succ)}/{n}); "
            f"error mean {np.mean(err):.2f} max {max(err):.1f} (<= 8: {sum(e <= 8 for e in err)}/{n}); "
            f"lost max {max(lost):.0%} (<= 1%: {sum(x <= 0.01 for x in lost)}/{n}); "
            f"jerk/tab max {max(jr):.3f}; settling mean {np.mean(settle):.1%} min {min(settle):.0%} "
            f"(>= 95%: {sum(s >= 0.95 for s in settle)}/{n})")


def pool_report(one: Callable[[Any], Dict[str, Any]], jobs: List[Any], procs: int,
                rows: Callable[[Dict[str, Any]], List[Tuple[str, Dict[str, Any]]]]) -> List[Dict[str, Any]]:
    """Run ``one`` over ``jobs`` in ``procs`` processes; print a line per seed and row
    (``rows(result)``: name and summary) as each seed ends, then each row's verdict over the
    seeds. Returns the results in seed order."""
    results: List[Dict[str, Any]] = []
    with mp.get_context("spawn").Pool(procs) as pool:
        for r in pool.imap_unordered(one, jobs):
            results.append(r)
            for name, m in rows(r):
                err = m["final_error_px"]
                print(f"{r['seed']:4d} {name:8s} succ {m['success_rate']:4.0%} settle {m['settling_rate']:4.0%} "
                      f"err {err if err is None else round(err, 1)} lost {m['ball_lost_rate']:4.0%} "
                      f"jerk/tab {m['jerk'] / r['tabular']['jerk']:.3f}", flush=True)
    results.sort(key=lambda r: r["seed"])
    tabs = [r["tabular"] for r in results]
    print(f"\n{len(results)} seeds; targets {TARGETS}")
    for k, (name, _) in enumerate(rows(results[0])):
        print(f"{name}: {verdict([rows(r)[k][1] for r in results], tabs)}", flush=True)
    print(f"load {os.getloadavg()}")
    return results


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", default="100-111")
    p.add_argument("--collect", default="{}", help="JSON dict of Args collection fields ({} = defaults)")
    p.add_argument("--variants", default="[{}]", help="JSON list of Args overrides for cvq_refined")
    p.add_argument("--cache", default="/work/goal-cache")
    p.add_argument("--procs", type=int, default=2)
    p.add_argument("--json", default=None, help="write every summary to this file")
    opts = p.parse_args()
    collection, variants = json.loads(opts.collect), json.loads(opts.variants)
    jobs = [(s, collection, variants, opts.cache) for s in seeds_of(opts.seeds)]
    print(f"load {os.getloadavg()}; collection {collection}; variants {variants}", flush=True)
    results = []
    with mp.get_context("spawn").Pool(opts.procs) as pool:
        for r in pool.imap_unordered(one_seed, jobs):
            results.append(r)
            tj = r["tabular"]["jerk"]
            print(line(r["seed"], "cvq", r["cvq"], tj), flush=True)
            print(line(r["seed"], "tabular", r["tabular"], tj), flush=True)
            for k, m in enumerate(r["variants"]):
                print(line(r["seed"], f"refined[{k}]", m, tj), flush=True)
    results.sort(key=lambda r: r["seed"])
    tabs = [r["tabular"] for r in results]
    print(f"\n{len(results)} seeds, collection {collection}", flush=True)
    print(f"cvq:        {verdict([r['cvq'] for r in results], tabs)}", flush=True)
    for k, v in enumerate(variants):
        print(f"refined[{k}] {v}: {verdict([r['variants'][k] for r in results], tabs)}", flush=True)
    print(f"load {os.getloadavg()}", flush=True)
    if opts.json:
        Path(opts.json).write_text(json.dumps(results, indent=1, default=float))


if __name__ == "__main__":
    main()
