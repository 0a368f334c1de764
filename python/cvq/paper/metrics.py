"""What ``metrics.json`` says about one reproduction: per method (the batch summary, replay,
goal vertex, refinement, step response), the data set, and the printed table."""
from __future__ import annotations

from typing import Any, Dict, List, Sequence, Tuple

import numpy as np

from cvq.agent import Agent
from cvq.data import Dataset
from cvq.envs import GOAL
from cvq.paper.evaluation import run_stats, summarize

__all__ = ["TASK_FLAGS", "task_stats", "replay_summary", "method_metrics", "dataset_metrics",
           "goal_vertex_report", "refine_report", "goal_vertex_experiences", "format_table", "OLD_METHOD_NAMES",
           "renamed_methods"]

#: BallChase's task events counted during collection (boolean ``info`` entries)
TASK_FLAGS = ("goal_reached", "ball_lost")
#: earlier names of methods, renamed when old metrics (or study run files) are read back
OLD_METHOD_NAMES = {"cvq_refined": "cvq_annealed"}


def renamed_methods(metrics: Dict[str, Any]) -> Dict[str, Any]:
    """``metrics`` (a metrics.json's content) with the methods of :data:`OLD_METHOD_NAMES`
    under their current names, in the same order; a key already current is kept as it is."""
    return {OLD_METHOD_NAMES.get(k, k) if OLD_METHOD_NAMES.get(k, k) not in metrics else k: v
            for k, v in metrics.items()}


def task_stats(meta: Dict[str, Any]) -> Dict[str, int]:
    """BallChase's counts from a data set's ``meta`` (see ``collect(info_flags=TASK_FLAGS)``);
    a data set without ``info_flags`` may hold them under these names directly."""
    legacy = ("episodes_goal", "goal_frames", "episodes_visiting_goal", "episodes_ball_lost")
    if "info_flags" not in meta and all(k in meta for k in legacy):
        return {k: meta[k] for k in legacy + ("episodes_truncated",)}
    goal, lost = meta["info_flags"]["goal_reached"], meta["info_flags"]["ball_lost"]
    return {"episodes_goal": goal["terminated_episodes"], "goal_frames": goal["frames"],
            "episodes_visiting_goal": goal["episodes"], "episodes_ball_lost": lost["terminated_episodes"],
            "episodes_truncated": meta["episodes_truncated"]}


def replay_summary(agent: Agent) -> Tuple[int, bool]:
    """Sweeps of offline replay and whether every fit ended stable: for a refined agent, over
    the fits of every round (its ``history`` proper is the last fit's), and with the sweeps
    of the annealing (Agent.anneal) if it ran."""
    h = agent.history
    annealed = h["anneal"]["sweeps"] if "anneal" in h else 0
    if "refine" in h:
        return sum(h["refine"]["sweeps"]) + annealed, all(h["refine"]["converged"])
    return h["sweeps"] + annealed, h["converged"]


def method_metrics(agent: Agent, per_start: List[Dict[str, Any]], step: Dict[str, Any],
                   fps: float) -> Dict[str, Any]:
    """One method's entry of ``metrics.json``: the batch summary, replay, goal vertex, step
    response (``fps``: the env's frames per second)."""
    m = summarize(per_start)
    m["sweeps"], m["converged"] = replay_summary(agent)
    m["goal_vertex"] = goal_vertex_report(agent)
    if "refine" in agent.history:
        m["refine"] = refine_report(agent)
    if "anneal" in agent.history:
        a = agent.history["anneal"]
        m["anneal"] = {"sweeps": a["sweeps"], "alpha_first": a["alpha"][0], "alpha_last": a["alpha"][-1],
                       "changed": int(sum(a["changed"]))}
    sr = run_stats(step, fps)
    m["step_response"] = {k: sr[k] for k in ("success", "time_to_goal_s", "final_error_px", "jerk", "ball_lost")}
    return m


def dataset_metrics(data: Dataset, agent: Agent) -> Dict[str, Any]:
    """The data set's entry of ``metrics.json`` (``agent``: one on the paper's grid, for the
    experiences that start at the goal vertex)."""
    return {"size": len(data), "frames": data.meta["frames"], "episodes": data.meta["episodes_started"],
            **task_stats(data.meta), "experiences_rewarded": int((data.r > 0).sum()),
            "experiences_from_goal_vertex": goal_vertex_experiences(data, agent),
            "fire_reasons": data.meta["fire_reasons"], "path": "dataset.npz"}


#: the rows of the paper task's printed table: (metric, format)
TABLE_ROWS = (("success_rate", "{:.0%}"), ("settling_rate", "{:.0%}"), ("ball_lost_rate", "{:.0%}"),
              ("time_to_goal_s", "{:.2f}"), ("final_error_px", "{:.1f}"), ("jerk", "{:.4f}"), ("sweeps", "{:d}"))


def format_table(metrics: Dict[str, Any], rows: Sequence[Tuple[str, str]] = TABLE_ROWS) -> str:
    """The printed table: one column per method present in ``metrics``, one row per metric of ``rows``."""
    methods = [m for m in metrics if isinstance(metrics[m], dict) and "success_rate" in metrics[m]]
    width = 16 + 14 * len(methods)
    lines = [f"{'metric':<16}" + "".join(f"{m:>14}" for m in methods), "-" * width]
    for key, fmt in rows:
        cells = ["n/a" if metrics[m].get(key) is None else fmt.format(metrics[m][key]) for m in methods]
        lines.append(f"{key:<16}" + "".join(f"{c:>14}" for c in cells))
    lines.append("-" * width)
    if all("final_error_runs" in metrics[m] for m in methods):
        kept = ", ".join(f"{m} {metrics[m]['final_error_runs']}/{metrics[m]['starts']}" for m in methods)
        lines.append(f"final_error_px over the runs that kept the ball: {kept}")
    d = metrics["dataset"]
    lines.append(f"data set: {d['size']} experiences from {d['frames']} frames, {d['episodes']} episodes; "
                 f"{metrics[methods[0]]['starts']} starts ({metrics['config']['batch_camera']} camera)")
    return "\n".join(lines)


def goal_vertex_report(agent: Agent) -> Dict[str, Any]:
    """The learned values at the representative state on the goal (128, 110): its best
    representative action and how flat its row of Q values is (max - min, and the gap between
    the best and the second best). With ``collect_goal="terminal"`` no experience starts inside
    the goal (the episode ends there), so this row is learned only from starts around it, from
    every side."""
    i = int(agent.state_grid.nearest(GOAL))
    row = np.asarray(agent.q)[i]
    order = np.argsort(row)[::-1]
    return {"vertex": np.asarray(agent.state_grid.vertices[i]).tolist(),
            "best_action": np.asarray(agent.action_grid.vertices[int(order[0])]).tolist(),
            "q_max": float(row[order[0]]), "q_min": float(row.min()),
            "best_minus_second": float(row[order[0]] - row[order[1]])}


def refine_report(agent: Agent) -> Dict[str, Any]:
    """What the refinement of a refined agent did: its grid, and per round the discontinuous
    edges and spikes found and the breakpoints inserted (by cause)."""
    h = agent.history["refine"]
    causes = [[ins["cause"] for ins in r["insertions"]] for r in h["rounds"]]
    return {"grid": list(agent.state_grid.shape), "vertices": len(agent.state_grid),
            "rounds": [{"discontinuous_edges": r["discontinuous_edges"], "spikes": r["spikes"],
                        "inserted_for_spikes": c.count("spike"), "inserted_for_edges": c.count("edge")}
                       for r, c in zip(h["rounds"], causes)],
            "sweeps": h["sweeps"], "stopped": h["stopped"]}


def goal_vertex_experiences(data: Dataset, agent: Agent) -> int:
    """How many experiences start nearest to the goal vertex (its Voronoi cell on the grid)."""
    if len(data) == 0:
        return 0
    i = int(agent.state_grid.nearest(GOAL))
    return int((np.asarray(agent.state_grid.nearest(data.x)) == i).sum())
