"""Issue 15, round 3: replay with a decreasing step size for the enhanced method, on the cached
data sets of ``bench/goal_study.py`` (tune on seeds >= 100 only; docs/refinement.md, "Round 3").

The paper's replay keeps alpha = 0.2 to the end, so every entry of the table is an average of
its last ~10 targets (in the data set's recorded order), not of its ~150 experiences; where the
actions' values differ by less than that noise (the far field: one interval moves the ball a
few pixels) the greedy action is the noise's. Each variant continues the fitted ``cvq`` agent
(same data, same table) with alpha halved every ``every`` sweeps ``halvings`` times, then
``tail`` sweeps at the last alpha (Robbins-Monro: the entries converge to the mean target).

    python bench/anneal_study.py --seeds 100-119 --variants '[{"halvings": 5, "every": 10, "tail": 20}]'
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any, Dict

sys.path.insert(0, str(Path(__file__).resolve().parent))
from goal_study import evaluate, key_of, pool_report  # noqa: E402
from refine_study import seeds_of, setup_of  # noqa: E402

import cvq  # noqa: E402
from cvq.data import Dataset  # noqa: E402
from cvq.paper.experiment import Args  # noqa: E402


def anneal(agent: cvq.Agent, data: Dataset, halvings: int, every: int, tail: int,
           shuffle: bool = False, seed: int = 0) -> None:
    alpha = agent.learner.alpha
    for h in range(halvings + 1):
        if h:
            alpha /= 2
        agent.learner.alpha = alpha
        n = every if h < halvings else tail
        agent.fit(data, max_sweeps=n, until_stable=False, shuffle=(seed * 1000 + h) if shuffle else None)


def one(job) -> Dict[str, Any]:
    seed, cache, variants = job
    out = Path(cache) / "default" / f"seed{seed}"
    args = replace(Args(), seed=seed, out=str(out), progress=False, workers=1, batch_camera="analytic")
    setup = setup_of(args)
    data = Dataset.load(out / "dataset.npz")
    res: Dict[str, Any] = {"seed": seed, "tabular": json.loads((out / "summary_tabular.json").read_text()),
                           "cvq": json.loads((out / "summary_cvq.json").read_text()), "variants": []}
    for v in variants:
        name = f"anneal_{key_of(v)}"
        cached = out / f"summary_{name}.json"
        if cached.exists():
            res["variants"].append(json.loads(cached.read_text()))
            continue
        agent = cvq.Agent.load(out / "agent_cvq.npz")
        anneal(agent, data, seed=seed, **v)
        path = agent.save(out / f"agent_{name}.npz")
        m = evaluate(args, setup, path)
        cached.write_text(json.dumps(m, default=float))
        res["variants"].append(m)
    return res


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="100-119")
    p.add_argument("--variants", default='[{"halvings": 5, "every": 10, "tail": 20}]')
    p.add_argument("--cache", default="/work/goal-cache")
    p.add_argument("--procs", type=int, default=2)
    o = p.parse_args()
    variants = json.loads(o.variants)
    jobs = [(s, o.cache, variants) for s in seeds_of(o.seeds)]
    pool_report(one, jobs, o.procs, lambda r: [("cvq", r["cvq"])] + [
        (f"v{k} {v}", m) for k, (v, m) in enumerate(zip(variants, r["variants"]))])

if __name__ == "__main__":
    main()
