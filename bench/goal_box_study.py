"""Tuning study of ``Args.goal_box`` (the goal's box in ``cvq_annealed``'s state grid) and
``Args.goal_attribution`` (the goal disc's experiences replayed from the goal) on one
data set per seed: the pipeline's collection once per seed (cached), then ``cvq_annealed``
trained with each ``goal_box`` value and evaluated on the protocol's starts.

Every stage is the pipeline's own (``experiment.collect_data``, ``make_agent``, ``train``,
``batch_starts``, ``evaluate_batch``, ``summarize``), so a value here gives the figures that
``cvq study --set goal_box=V`` gives for ``cvq_annealed`` on the same seed, at a fraction of the
cost (the collection, most of a run, is paid once per seed rather than once per value).

    python bench/goal_box_study.py --seeds 100-119 --values None,box=0.5,attr=1 --cache runs/goalbox-cache \\
        --study runs/goalres-base --out runs/goalbox.json

``--study DIR``: a ``cvq study`` folder of the same seeds at the defaults, whose tabular jerk
gives the per-seed jerk target (at most 1/10 of tabular's). Tune on seeds 100 and above only.
"""
from __future__ import annotations

import argparse
import json
import pickle
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from cvq.data import Dataset
from cvq.envs import GOAL
from cvq.paper import experiment
from cvq.paper.args import Args
from cvq.paper.study.settings import parse_seeds

TARGETS = {"success_rate": (">=", 0.90), "final_error_px": ("<=", 8.0), "ball_lost_rate": ("<=", 0.01),
           "settling_rate": (">=", 0.95)}


def collected(seed: int, cache: Path, base: Args):
    """The seed's data set and setup, collected once by the pipeline and kept in ``cache``."""
    folder = cache / f"seed-{seed}"
    if (folder / "setup.pkl").exists():
        return Dataset.load(folder / "dataset.npz"), pickle.loads((folder / "setup.pkl").read_bytes())
    run = experiment.Run.start(replace(base, seed=seed, out=str(folder)), quiet=True)
    data = experiment.collect_data(run)
    (folder / "setup.pkl").write_bytes(pickle.dumps(run.setup))
    return data, run.setup


def vertex_action(agent, point):
    """The best representative action of the vertex at ``point`` and its gap to the second best."""
    grid = agent.state_grid
    i = int(grid.nearest(np.asarray(point, dtype=np.float64)))
    row = np.sort(agent.q[i])
    return (np.asarray(agent.action_grid.vertices[int(np.argmax(agent.q[i]))]).round(2).tolist(),
            float(row[-1] - row[-2]))


def settings(value):
    """A variant's settings: None (the defaults), a number or ``box=V`` (``goal_box``), ``attr=V``
    (``goal_attribution``; ``attr=None`` turns it off)."""
    if value is None:
        return {}
    if isinstance(value, float):
        return {"goal_box": value}
    key, v = value.split("=")
    return {{"box": "goal_box", "attr": "goal_attribution"}[key]: None if v == "None" else float(v)}


def evaluate(seed: int, value, data, setup, base: Args, cache: Path):
    args = replace(base, seed=seed, **settings(value))
    agent = experiment.make_agent(setup, "cvq_annealed", args)
    experiment.train(agent, data, args, enhanced=True, goal_tolerance=setup.goal_tolerance)
    path = agent.save(cache / f"seed-{seed}" / f"agent_goal_box={value}.npz")
    starts = experiment.batch_starts(args, setup.max_bearing)
    stats = experiment.evaluate_batch(path, starts, camera=args.batch_camera, goal_tolerance=args.goal_tolerance,
                                      frames=setup.eval_frames, workers=1, progress=False)
    s = experiment.summarize(stats)
    above = (GOAL[0], GOAL[1] - 27.5)
    s.update(grid=list(agent.state_grid.shape), goal_vertex=vertex_action(agent, GOAL),
             vertex_above=vertex_action(agent, above))
    return s


def tabular_jerk(study: Path, seed: int):
    f = study / "runs" / f"seed-{seed}.json"
    return json.loads(f.read_text())["metrics"]["tabular"]["jerk"] if f.exists() else None


def passes(s, tab_jerk):
    ok = all((s[k] >= v) if op == ">=" else (s[k] is not None and s[k] <= v) for k, (op, v) in TARGETS.items())
    return ok and (tab_jerk is None or s["jerk"] <= tab_jerk / 10)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", required=True)
    p.add_argument("--values", default="None,attr=1", help="variants, comma-separated: None (the defaults), "
                   "box=V or V (goal_box), attr=V (goal_attribution)")
    p.add_argument("--cache", default="runs/goalbox-cache")
    p.add_argument("--study", default=None)
    p.add_argument("--out", default="runs/goalbox.json")
    a = p.parse_args(argv)
    seeds = parse_seeds(a.seeds)
    if min(seeds) < 100:
        sys.exit("tune on seeds 100 and above")
    values = [None if v == "None" else (v if "=" in v else float(v)) for v in a.values.split(",")]
    base = Args(batch_camera="analytic", workers=1, progress=False, figures=False)
    cache, out = Path(a.cache), Path(a.out)
    results = json.loads(out.read_text()) if out.exists() else {}
    for seed in seeds:
        data, setup = collected(seed, cache, base)
        tab = tabular_jerk(Path(a.study), seed) if a.study else None
        for v in values:
            key = f"{seed}/{v}"
            if key not in results:
                results[key] = evaluate(seed, v, data, setup, base, cache)
                out.write_text(json.dumps(results, indent=1))
            s = results[key]
            print(f"seed {seed} goal_box={v}: success {s['success_rate']:.0%} settle {s['settling_rate']:.0%} "
                  f"err {s['final_error_px']:.1f} lost {s['ball_lost_rate']:.0%} grid {s['grid']} "
                  f"goal {s['goal_vertex']} above {s['vertex_above']} all targets {passes(s, tab)}", flush=True)
    for v in values:
        rows = [results[f"{s}/{v}"] for s in seeds]
        n_ok = sum(passes(r, tabular_jerk(Path(a.study), s) if a.study else None) for r, s in zip(rows, seeds))
        print(f"goal_box={v}: success mean {np.mean([r['success_rate'] for r in rows]):.1%} min "
              f"{min(r['success_rate'] for r in rows):.0%}; error mean "
              f"{np.mean([r['final_error_px'] for r in rows]):.2f} max {max(r['final_error_px'] for r in rows):.1f}; "
              f"settling {np.mean([r['settling_rate'] for r in rows]):.1%}; all targets {n_ok}/{len(seeds)}")


if __name__ == "__main__":
    main()
