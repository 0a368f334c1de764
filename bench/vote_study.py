"""Issue 15, round 3: the vote of eq. (6)-(7) for the enhanced method, on the cached data sets
of ``bench/goal_study.py`` (tune on seeds >= 100 only; docs/refinement.md, "Round 3").

Eq. (6)-(7) gives every representative state of the cell the vote of its contribution value
w_i for its best representative action. A vertex whose row of Q is flat (best minus
second-best Q, its *gap*, near zero) votes as loudly as a decided one, and on some data sets
two such vertices far from the goal pick "hold still", so the robot never moves. Each variant
below re-weighs the votes of the learned ``cvq`` agent (same table, same data):

* ``paper``: eq. (6)-(7) as published (the check: it must equal ``cvq``'s summary);
* ``gap``: w_i g_i, normalised (a vertex votes by how decided it is);
* ``gap_rel``: w_i g_i / (|Q_best,i| + eps): the gap relative to the row's value;
* ``argmax``: the representative action maximising eq. (5), argmax_j sum_i w_i Q_ij.

    python bench/vote_study.py --seeds 100-119 --variants paper,gap,gap_rel,argmax
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any, Dict

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from goal_study import pool_report  # noqa: E402
from refine_study import seeds_of, setup_of  # noqa: E402

import cvq  # noqa: E402
from cvq.paper.evaluation import evaluate_batch, summarize  # noqa: E402
from cvq.paper.experiment import Args, batch_starts  # noqa: E402

VARIANTS = ("paper", "gap", "gap_rel", "argmax")


class VotePolicy:
    """The greedy policy of a loaded ``cvq`` agent with the votes of eq. (6) re-weighed."""

    def __init__(self, agent: cvq.Agent, mode: str) -> None:
        self.agent, self.mode = agent, mode
        q = np.asarray(agent.learner.q, dtype=np.float64)
        self.q = q
        self.best = np.argmax(q, axis=1)  # ties to the lowest index, as the core
        top2 = -np.sort(-q, axis=1)[:, :2]
        self.gap = top2[:, 0] - top2[:, 1]
        self.rel = self.gap / (np.abs(top2[:, 0]) + 1e-9)
        self.actions = np.asarray(agent.learner.action_grid.vertices, dtype=np.float64)
        self.grid = agent.learner.state_grid

    def act(self, obs) -> np.ndarray:
        if self.mode == "paper":
            return self.agent.act(obs)
        idx, w = self.grid.weights(np.asarray(obs, dtype=np.float64))
        idx, w = np.asarray(idx), np.asarray(w)
        if self.mode == "argmax":
            return self.actions[int(np.argmax(w @ self.q[idx]))].astype(np.float32)
        vote = w * (self.gap[idx] if self.mode == "gap" else self.rel[idx])
        if vote.sum() <= 0:
            vote = w
        u = (vote / vote.sum()) @ self.actions[self.best[idx]]
        return u.astype(np.float32)


def load_vote_policy(spec: str) -> VotePolicy:
    path, mode = spec.rsplit("|", 1)
    return VotePolicy(cvq.Agent.load(path), mode)


def one(job) -> Dict[str, Any]:
    seed, cache, variants = job
    out = Path(cache) / "default" / f"seed{seed}"
    args = replace(Args(), seed=seed, out=str(out), progress=False, workers=1, batch_camera="analytic")
    setup = setup_of(args)
    starts = batch_starts(args, setup.max_bearing)
    res: Dict[str, Any] = {"seed": seed, "tabular": json.loads((out / "summary_tabular.json").read_text())}
    for v in variants:
        cached = out / f"summary_vote_{v}.json"
        if cached.exists():
            res[v] = json.loads(cached.read_text())
            continue
        runs = evaluate_batch(Path(f"{out / 'agent_cvq.npz'}|{v}"), starts, camera="analytic",
                              goal_tolerance=args.goal_tolerance, frames=setup.eval_frames,
                              workers=1, progress=False, load_policy=load_vote_policy)
        res[v] = summarize(runs)
        cached.write_text(json.dumps(res[v], default=float))
    return res


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="100-119")
    p.add_argument("--variants", default=",".join(VARIANTS))
    p.add_argument("--cache", default="/work/goal-cache")
    p.add_argument("--procs", type=int, default=2)
    o = p.parse_args()
    variants = o.variants.split(",")
    jobs = [(s, o.cache, variants) for s in seeds_of(o.seeds)]
    pool_report(one, jobs, o.procs, lambda r: [(v, r[v]) for v in variants])

if __name__ == "__main__":
    main()
