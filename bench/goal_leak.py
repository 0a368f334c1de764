"""Issue 15, a diagnosis (no tuning): which experiences feed the entries of a vertex next to the
goal. Rebuilds a seed's default pipeline up to the fitted `cvq` (collection, fit; no batch),
prints the Q rows of the goal vertex and of VERTEX, and, for VERTEX's best three actions, the
experiences that update them (eq. 9: those whose state has a contribution value at VERTEX):
how many, their summed contribution, the share of it from intervals that start inside the
goal disc, their mean rewards inside and outside the disc, and how far the ball moved in y.

    python bench/goal_leak.py --seed 15 --vertex 128,82.5
"""
import argparse
import tempfile

import numpy as np

from cvq.envs import GOAL
from cvq.paper.args import Args
from cvq.paper.experiment import Run, collect_data, make_agent, train


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=15)
    ap.add_argument("--vertex", default="128,82.5", help="a representative state, x,y in px")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as out:
        run = Run.start(Args(seed=a.seed, out=out, progress=False), quiet=True)
        data = collect_data(run)  # the pipeline's stage 1, as `cvq reproduce` runs it
    agent = make_agent(run.setup, "cvq", run.args)
    train(agent, data, run.args)
    grid, actions, q = agent.state_grid, agent.action_grid, agent.learner.q
    goal = grid.nearest(np.asarray(GOAL, float))
    v = grid.nearest(np.array([float(t) for t in a.vertex.split(",")]))
    for name, vertex in (("goal", goal), (f"vertex {a.vertex}", v)):
        row = q[vertex]
        print(name, "best actions (index, Q):", [(int(j), round(float(row[j]), 3)) for j in np.argsort(row)[::-1][:4]])
    share = grid.dense_weights(data.x)[:, v]  # each experience's contribution value at v (eq. 2)
    action = actions.nearest(data.u)
    in_disc = np.hypot(*(data.x - np.asarray(GOAL)).T) <= run.setup.goal_tolerance
    dy = data.x_next[:, 1] - data.x[:, 1]
    for j in np.argsort(q[v])[::-1][:3]:
        s = (share > 0) & (action == j)
        inside, outside = s & in_disc, s & ~in_disc
        print(f"action {int(j)}: experiences {int(s.sum())}, contribution {share[s].sum():.1f}, "
              f"from the disc {share[inside].sum() / max(share[s].sum(), 1e-12):.3f} "
              f"(mean reward {data.r[inside].mean() if inside.any() else float('nan'):.2f}), "
              f"outside: mean reward {data.r[outside].mean():.3f}, mean dy {dy[outside].mean():.2f} px")

if __name__ == "__main__":
    main()
