"""Issue 15, a diagnosis (no tuning): which experiences feed the entries of a vertex next to the
goal. Rebuilds a seed's default pipeline up to the fitted `cvq` (collection, fit; no batch),
prints the Q rows of the goal vertex and of VERTEX, and, for VERTEX's best three actions, the
experiences that update them (eq. 9: those whose state has a contribution value at VERTEX):
how many, their summed contribution, the share of it from intervals that start inside the
goal disc, their mean rewards inside and outside the disc, and how far the ball moved in y.

    python bench/goal_leak.py --seed 15 --vertex 128,82.5
"""
import argparse

import numpy as np

from cvq.data import collect
from cvq.paper.args import Args
from cvq.paper.experiment import collection_env, make_agent, train
from cvq.paper.metrics import TASK_FLAGS

GOAL = np.array([128.0, 110.0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=15)
    ap.add_argument("--vertex", default="128,82.5", help="a representative state, x,y in px")
    a = ap.parse_args()
    args = Args(seed=a.seed)
    env = collection_env(args)
    agent = make_agent(env, "cvq", args)
    data = collect(env, args.collect_frames, seed=args.seed, state_grid=agent.state_grid,
                   timing=agent.timing_spec, explore=args.explore, action_grid=agent.action_grid,
                   info_flags=TASK_FLAGS)
    env.close()
    train(agent, data, args)
    grid, actions, q = agent.state_grid, agent.action_grid, agent.learner.q

    def vertex(p):
        idx, w = grid.weights(np.asarray(p, float))
        return int(idx[np.argmax(w)])

    v = vertex([float(t) for t in a.vertex.split(",")])
    for name, p in (("goal", GOAL), (f"vertex {a.vertex}", None)):
        row = q[vertex(p) if p is not None else v]
        print(name, "best actions (index, Q):", [(int(j), round(float(row[j]), 3)) for j in np.argsort(row)[::-1][:4]])
    share = np.zeros(len(data))
    action = np.zeros(len(data), int)
    for k in range(len(data)):
        idx, w = grid.weights(data.x[k])
        share[k] = w[idx == v].sum()
        ui, uw = actions.weights(data.u[k])
        action[k] = int(ui[np.argmax(uw)])
    in_disc = np.hypot(*(data.x - GOAL).T) <= 10.0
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
