"""Build notebooks/tutorial.ipynb from the cells below, execute it and write it with its outputs.

    python notebooks/build.py            # after changing a cell; about two minutes on 2 cores

The notebook is committed executed, so that a reader on GitHub sees every figure; the tests
re-execute it into a temporary folder (tests/test_experiment.py).
"""
from pathlib import Path

import nbclient
import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

ROOT = Path(__file__).resolve().parent.parent
md, code = new_markdown_cell, new_code_cell

cells = [
md(r"""# cvq tutorial: continuous valued Q-learning on the ball-chasing robot

This notebook walks through *Continuous Valued Q-learning for Vision-Guided Behavior Acquisition*
(Takahashi, Takeda and Asada, 1999) with cvq's public API: the representative states and their
contribution values, the time to update, random exploration, offline learning of the paper's
method and of standard Q-learning from the same data, the annealed replay of the reproduction's
enhanced row, and the step responses of figures 7 and 8. It uses small settings so that it runs in
a few minutes; `cvq reproduce` runs the whole experiment with the paper's settings.

To run it yourself: `pip install -e '.[notebook]'` and `jupyter lab notebooks/tutorial.ipynb`."""),
code("""import gymnasium as gym
import numpy as np

import cvq                                   # registers cvq/BallChase-v0
from cvq.paper import evaluation, plots      # the paper's evaluation protocol and figures

SEED = 0"""),
md(r"""## 1. Representative states and contribution values (eq. 2-4)

The robot sees the centroid of the ball in its 256 x 220 camera image. The image is tessellated
into a 9 x 9 grid of *representative states* $s_i$, the two wheel torques into a 5 x 5 grid of
representative actions. A continuous input $x$ is represented by its **contribution values** to
the $2^n$ vertices of the cell holding it, each the volume of the box diagonally opposite that
vertex (eq. 2-3); they sum to one (eq. 4)."""),
code("""state_grid = cvq.Grid(low=[0, 0], high=[256, 220], num=[9, 9])
idx, w = state_grid.weights([100.0, 60.0])
for i, wi in zip(idx, w):
    print(f"vertex {int(i):2d} at {state_grid.vertices[i]}: contribution {wi:.3f}")
print("sum (eq. 4):", round(float(w.sum()), 12))"""),
md(r"""## 2. The environment and the agent

`cvq/BallChase-v0` is the paper's robot on pybullet. `camera="analytic"` projects the ball with the
same camera model instead of rendering and segmenting the image (within 1 px, much faster).
`cvq.Agent(env)` builds the grids from the env's spaces (9 x 9 states, 5 x 5 actions, alpha 0.2,
gamma 0.9: the paper's)."""),
code("""env = gym.make("cvq/BallChase-v0", camera="analytic")
agent = cvq.Agent(env, seed=SEED)
agent"""),
md(r"""## 3. Random exploration, held until the time to update (section 3.3)

With a rough grid one frame of motion rarely changes the state, and updating after every frame
underestimates Q: the paper's **state-action deviation problem**. So a random action is held until
the **time to update**: the contribution value of the dominant representative state peaks, nothing
has changed for `timeout` frames, or the episode ends. `cvq.data.collect` drives the env that way
and returns the experiences $(x, u, r, x', \text{terminal})$ of each interval.

*Where* the exploration goes decides what can be learned. Random torques from the env's own starts
(the ball 0.8-3 m away, the episode ending at the goal) pass through the goal but never rest in it,
and hardly see the image's lower rows: the goal's representative state never learns to stop. The
env therefore recommends its collection, `env.unwrapped.collection()`, which `collect` follows:
the representative actions held (the zero torque among them), episodes that go on through the
goal, a fifth of them starting at the goal with the robot at rest. `cvq reproduce` collects the
same way. Figure 5 of the paper shows where the ball was seen: first the plain collection
(`cvq.CollectionSpec()`), then the recommended one."""),
code("""print(env.unwrapped.collection())
kw = dict(seed=SEED, state_grid=agent.state_grid, action_grid=agent.action_grid, info_flags=("goal_reached",))
plain = cvq.data.collect(env, 60_000, collection=cvq.CollectionSpec(), **kw)
data = cvq.data.collect(env, 60_000, **kw)
for d in (plain, data):
    print(f"{d.meta['collection']['spec']:20s} {d}, goal frames {d.meta['info_flags']['goal_reached']['frames']}")
plots.centroid_distribution(plain, agent.state_grid)"""),
code("""plots.centroid_distribution(data, agent.state_grid)"""),
code("""plots.action_distribution(data, agent.action_grid)   # figure 6: the 25 representative torques"""),
md(r"""## 4. Learning offline from the same data (eq. 5-9, and eq. 1)

Continuous valued Q-learning interpolates the table, $Q(x,u)=\sum_i\sum_j w_i^x w_j^u Q_{ij}$ (eq. 5);
its greedy command mixes each representative state's best representative action by the state's
contribution (eq. 6-7), and an experience moves every contributing $Q_{ij}$ toward the target by
$\alpha w_i^x w_j^u$ (eq. 9). Standard Q-learning (eq. 1) updates the nearest pair only. Both are
replayed over the same data until their greedy policies stop changing (`Agent.fit`).

**Annealed replay** (`Agent.anneal`) is what the reproduction's enhanced row adds: with alpha fixed at
0.2, eq. (9) makes every entry an average of its last ~9 targets, and far from the goal, where one
interval moves the ball a few pixels whatever the action, which action's last targets ran high
decides the greedy action, and the robot may stall. The replay goes on with alpha halved three
times, so that each entry settles on the mean of its targets. The agents below are labelled by what
they are (`plots.agent_label`: their method and history); `on_plain` is the paper's method on the
plain collection."""),
code("""on_plain = cvq.Agent(env, seed=SEED)
on_plain.fit(plain)
agent.fit(data)
tabular = cvq.Agent(env, method="tabular", seed=SEED)
tabular.fit(data)
annealed = cvq.Agent(env, seed=SEED)
annealed.fit(data)
annealed.anneal(data)
agents = {plots.agent_label(a): a for a in (agent, tabular, annealed)}
for name, a in agents.items():
    print(f"{name:50s} {a.history['sweeps']} sweeps, converged {a.history['converged']}")"""),
md(r"""## 5. Step responses (figures 7 and 8)

The ball 3 m away at 10 degrees; each greedy policy acts on every frame through the **rendered**
camera (TinyRenderer image, colour segmentation). The run goes on past the goal, so that overshoot
and oscillation show; only losing the ball ends it."""),
code("""rendered = gym.make("cvq/BallChase-v0")
tol = evaluation.goal_tolerance_of(rendered)
step = {name: evaluation.run_policy(rendered, a, seed=SEED, distance=3.0, bearing=10.0, frames=400,
                                    goal_tolerance=tol) for name, a in agents.items()}
rendered.close()
plots.step_response_error(step, tol, fps=evaluation.fps_of(env))"""),
code("""plots.motor_commands(step, fps=evaluation.fps_of(env))"""),
md(r"""## 6. Statistics over seeded starts

The reproduction's protocol (`cvq.paper.evaluation`): starts with the ball 3 m away at bearings
spread across the view; success is reaching the env's 10 px goal disc, the final error the mean
distance from the goal over the last second, the jerk the mean squared change of the command."""),
code("""fps = evaluation.fps_of(env)
max_bearing = evaluation.widest_bearing(env, 3.0)
starts = evaluation.start_list(SEED, 20, 3.0, 0.8 * max_bearing)
rows = {f"{plots.agent_label(on_plain)} (plain collection)": on_plain, **agents}
for name, a in rows.items():
    stats = [evaluation.run_stats(evaluation.run_policy(env, a, seed=s["seed"], distance=3.0,
                                                        bearing=s["ball_bearing"], frames=400,
                                                        goal_tolerance=tol), fps)
             for s in starts]
    m = evaluation.summarize(stats)
    err = "n/a" if m["final_error_px"] is None else f"{m['final_error_px']:.1f} px"
    print(f"{name:62s} success {m['success_rate']:4.0%}  lost {m['ball_lost_rate']:4.0%}  "
          f"final error {err:>8s}  jerk {m['jerk']:.4f}")"""),
md(r"""What the numbers say (one seed and 60,000 frames here; `cvq study --seeds 0-19` at the defaults
gives the figures of record, README and `docs/reproduction.md`):

* **The collection makes the paper's method work.** On the plain collection the goal's state has
  hardly been seen and has never held still (compare the goal frames above), and the greedy policy
  stops short of the goal; on the recommended collection the same learner reaches it and rests there.
* **Annealed replay** settles what a constant alpha leaves to an entry's last few targets. On this
  seed plain `cvq` needs no help; over 20 seeds the annealing lifts the success from 70% to 94%
  and the final error from 15 to 2 px, where far-field stalls decided the plain rows.
* **Tabular loses the ball** because its command is quantised: the nearest representative state's
  best representative action, constant over a 32 x 27.5 px cell and jumping between the 25 torques
  at its edge (its jerk is hundreds of times cvq's, figure 8). The state-action deviation problem
  (section 3.3) bites it harder: its state changes only when the ball crosses a cell edge, so one
  held action's value averages over every place in the cell, and a full-torque turn learned there
  swings the ball across the 35-degree half-view and out of it. cvq's contribution values blend the
  neighbours' actions, so its turn eases off as the ball nears the centre column (figures 7 and 8).

`Agent.refine` (the authors' follow-up, Takeda et al. 2000, 2001) refines the state grid where the
greedy action is discontinuous; on this data it did not help (`docs/refinement.md`)."""),
md(r"""## 7. Saving, and learning online

`cvq.save` / `cvq.load` (or `Agent.save` / `Agent.load`) keep a learner, an agent or a data set in
one `.npz` file. `Agent.learn` is the paper's loop online, in Stable-Baselines3's form."""),
code("""import tempfile, os
path = cvq.save(agent, os.path.join(tempfile.mkdtemp(), "agent.npz"))
same = cvq.load(path)
print(path.name, np.array_equal(same.q, agent.q))
online = cvq.Agent(env, seed=SEED).learn(env, total_timesteps=5_000)
print("online:", online.num_timesteps, "frames")
env.close()"""),
md(r"""`cvq reproduce` runs all of this with the paper's settings (400,000 frames, 50 starts, the rendered
camera for the statistics) and writes figures 5-9 and `metrics.json`; `cvq study` repeats it over
seeds and settings. See the README and `docs/reproduction.md`."""),
]

nb = new_notebook(cells=cells, metadata={"kernelspec": {"name": "python3", "display_name": "Python 3",
                                                          "language": "python"},
                                           "language_info": {"name": "python"}})
nbclient.NotebookClient(nb, timeout=900, kernel_name="python3", record_timing=False,
                        resources={"metadata": {"path": str(ROOT / "notebooks")}}).execute()
for c in nb.cells:
    c.metadata.pop("execution", None)  # timings change on every run
nbformat.write(nb, ROOT / "notebooks" / "tutorial.ipynb")
print("wrote", ROOT / "notebooks" / "tutorial.ipynb")
