"""The non-cvq methods of ``bench/classic.py``: tile coding, SB3 DQN/SAC, d3rlpy BC/IQL/CQL.

Each ``run_*`` takes ``(out, task, method, seed, frames)`` and returns the cell's record
(metrics from ``_common.eval_episodes``, ``experience_s``, ``learning_s``, settings). The
online ones (tiles, SB3) also record their learning curve (``curve``: ``[[frames, mean_return],
...]`` at :data:`_common.CURVE_FRAMES` up to the budget) and the learning CPU time without the
env's (``learning_cpu_s``, ``curve_learning_cpu_s``). Torch runs on one thread. Imported only when a cell of these methods runs (needs ``.[classic]``).

* ``tiles``: mushroom-rl's ``TrueOnlineSARSALambda`` (van Seijen and Sutton 2014) on
  ``Tiles`` features, online. Chosen over ``SARSALambdaContinuous`` (accumulating traces)
  because true online SARSA(lambda) is the form Sutton and Barto use for their tile-coded
  Mountain Car (sec. 12.8) and is markedly less sensitive to the step size, which matters in a
  bench that tunes nothing. Settings (:data:`TILES`): mushroom-rl's Mountain Car example (10
  tilings, step size 0.1 / tilings, lambda 0.9), 10 tiles per axis where that keeps a tiling at
  <= 10^4 tiles (4 per axis on Acrobot's 6 axes), epsilon 0.1 (the example's 0 relies on
  optimistic initial values, which CartPole's positive rewards do not give), gamma 0.99 per
  frame, the tiles over the same box as cvq's grid. On Box-action tasks the action is
  discretised to 5 evenly spaced values per axis over the box (cvq's 5 representative
  actions per axis; on a 2-D box their 25 combinations). :func:`tiles_agent` and
  :func:`tiles_learn` are the learner and its loop, shared with ``bench/peers.py``'s BallChase run.
* ``dqn`` / ``sac``: ``DQN("MlpPolicy", env)`` / ``SAC("MlpPolicy", env)``, SB3 2.9 defaults;
  ``dqn_zoo`` / ``sac_zoo``: rl-baselines3-zoo's tuned settings for the task (:data:`ZOO`,
  copied from the zoo's ``hyperparams/*.yml``; rl-zoo3 is not a dependency).
* ``bc`` / ``iql`` / ``cql``: d3rlpy 2.8 defaults (``BCConfig``/``DiscreteBCConfig``,
  ``IQLConfig``, ``CQLConfig``/``DiscreteCQLConfig``), with only a ``MinMaxActionScaler``
  over the action box on Box tasks (d3rlpy's policies act in [-1, 1]), trained for
  :data:`D3RLPY_STEPS` gradient steps on an ``MDPDataset`` of the frames of the cvq data
  set's random run (``classic.random_data``). d3rlpy has no discrete IQL: ``iql`` is Box only.
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Any, Callable, Dict, Optional, Tuple

import gymnasium as gym
import numpy as np

from _common import CURVE_FRAMES, Clock, Curve, TimedEnv, eval_episodes, sb3_checkpoints, write_result

#: tile coding settings (see the module docstring)
TILES = {"tilings": 10, "max_tiles_per_tiling": 10_000, "max_tiles_per_axis": 10, "alpha": 0.1,
         "lambda": 0.9, "epsilon": 0.1, "gamma": 0.99, "box_actions": 5}
#: gradient steps of every d3rlpy cell (d3rlpy's examples train 500k-1M: cut to fit the session)
D3RLPY_STEPS = int(os.environ.get("CLASSIC_D3RLPY_STEPS", 10_000))


def _torch_one_thread() -> None:
    import torch

    torch.set_num_threads(1)


def _quiet_d3rlpy() -> None:
    """d3rlpy logs through structlog at info level to stdout: keep warnings only."""
    import logging

    import structlog

    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.WARNING))


def _action_values(env: gym.Env) -> np.ndarray:
    """The discrete actions the tile coder chooses among: a Discrete env's own, or on a Box
    ``TILES["box_actions"]`` evenly spaced values per axis (all their combinations, one row each;
    cvq's representative actions)."""
    space = env.action_space
    if isinstance(space, gym.spaces.Discrete):
        return np.arange(int(space.n))
    axes = [np.linspace(float(lo), float(hi), TILES["box_actions"]) for lo, hi in zip(space.low, space.high)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(axes))


class TilesPolicy:
    """Greedy ``predict`` (and ``act``) of a tile-coded linear Q: argmax over the actions (first on ties)."""

    def __init__(self, agent: Any, values: np.ndarray, discrete: bool) -> None:
        self.agent, self.values, self.discrete = agent, values, discrete

    def action(self, j: int):
        return int(self.values[j]) if self.discrete else np.asarray(self.values[j], dtype=np.float32)

    def predict(self, obs, deterministic: bool = True):
        q = self.agent.Q.predict(self.agent.phi(np.asarray(obs, dtype=np.float64)))
        return self.action(int(np.argmax(np.asarray(q).ravel()))), None

    def act(self, obs):
        return self.predict(obs)[0]


def tiles_agent(low: np.ndarray, high: np.ndarray, n_actions: int) -> Tuple[Any, Dict[str, Any]]:
    """mushroom-rl's ``TrueOnlineSARSALambda`` on ``Tiles`` over the box [low, high] with
    :data:`TILES`' settings, and those settings as recorded. Seed numpy's global generator
    first: mushroom-rl draws the tiling offsets and the exploration from it."""
    # mushroom-rl's optional Gym wrapper imports pybullet_envs, which breaks on the gym 0.26 it
    # pulls in (AttributeError, not ImportError): make that optional import fail the way it expects.
    sys.modules.setdefault("pybullet_envs", None)  # type: ignore[arg-type]
    from mushroom_rl.algorithms.value import TrueOnlineSARSALambda
    from mushroom_rl.core.environment import MDPInfo
    from mushroom_rl.features import Features
    from mushroom_rl.features.tiles import Tiles
    from mushroom_rl.policy import EpsGreedy
    from mushroom_rl.utils import spaces
    from mushroom_rl.utils.parameters import Parameter

    n = len(low)
    per_axis = min(TILES["max_tiles_per_axis"], int(TILES["max_tiles_per_tiling"] ** (1.0 / n) + 1e-9))
    phi = Features(tilings=Tiles.generate(TILES["tilings"], [per_axis] * n, low, high))
    info = MDPInfo(spaces.Box(low, high), spaces.Discrete(n_actions), gamma=TILES["gamma"], horizon=10_000)
    agent = TrueOnlineSARSALambda(info, EpsGreedy(Parameter(TILES["epsilon"])),
                                  Parameter(TILES["alpha"] / TILES["tilings"]), TILES["lambda"], phi,
                                  approximator_params=dict(input_shape=(phi.size,), output_shape=(n_actions,),
                                                           n_actions=n_actions))
    return agent, {**TILES, "tiles_per_axis": per_axis, "features": int(phi.size),
                   "box_low": np.asarray(low).tolist(), "box_high": np.asarray(high).tolist()}


def tiles_learn(env: gym.Env, policy: TilesPolicy, frames: int, seed: int, curve: Curve,
                evaluate: Callable[[], Dict[str, Any]],
                at_checkpoint: Optional[Callable[[int, Dict[str, Any]], None]] = None) -> None:
    """``frames`` frames of online true online SARSA(lambda) on ``env`` (reset with ``seed``
    first), ``evaluate()`` at each of ``curve``'s checkpoints, then ``at_checkpoint(frames,
    metrics)``."""
    agent = policy.agent
    state, _ = env.reset(seed=seed)
    agent.episode_start()
    for t in range(1, frames + 1):
        j = int(np.asarray(agent.draw_action(np.asarray(state, dtype=np.float64))).ravel()[0])
        nxt, r, term, trunc, _ = env.step(policy.action(j))
        agent.fit([(np.asarray(state, dtype=np.float64), np.array([j]), float(r),
                    np.asarray(nxt, dtype=np.float64), bool(term), bool(term or trunc))])
        if term or trunc:
            agent.next_action = None  # the action drawn for the final state is not the next episode's
            agent.episode_start()
            state, _ = env.reset()
        else:
            state = nxt
        if curve.due(t):
            m = curve.record(t, evaluate)
            if at_checkpoint is not None:
                at_checkpoint(t, m)


def run_tiles(out: Path, task, method: str, seed: int, frames: int) -> Dict[str, Any]:
    """One online run to ``frames`` with its learning curve (:data:`_common.CURVE_FRAMES`).
    The learner has no schedule over its budget (constant epsilon and step size), so the run's
    state at a smaller budget of ``classic.BUDGETS`` is that budget's run: its cell is written
    here too (if missing)."""
    from classic import BUDGETS, METHODS, result_path

    np.random.seed(seed)
    clock = Clock()
    env = TimedEnv(task.make(), clock)
    low, high = task.observation_box(env)
    values = _action_values(env)
    discrete = isinstance(env.action_space, gym.spaces.Discrete)
    agent, settings = tiles_agent(low, high, len(values))
    settings["actions"] = np.asarray(values, dtype=float).tolist()
    policy = TilesPolicy(agent, values, discrete)
    curve = Curve(clock, sorted({*(c for c in CURVE_FRAMES if c <= frames), frames}))

    def record(at: int, metrics: Dict[str, Any]) -> Dict[str, Any]:
        return {"experience_s": clock.env_s, "learning_s": curve.learning_s(), "learning_cpu_s": curve.learning_cpu_s(),
                "env_cpu_s": clock.env_cpu_s, "frames_learned": at, "metrics": metrics, **curve.upto(at),
                "settings": settings}

    def at_checkpoint(at: int, metrics: Dict[str, Any]) -> None:
        cell_ = (task.env_id, method, seed, at)
        if at < frames and at in BUDGETS and not result_path(out, cell_).exists():
            write_result(result_path(out, cell_), {
                "task": task.env_id, "method": method, "seed": seed, "frames": at, "source": METHODS[method].source,
                "loadavg_start": list(os.getloadavg()), "checkpoint_of": frames, **record(at, metrics)})

    tiles_learn(env, policy, frames, seed, curve, lambda: eval_episodes(task.env_id, policy), at_checkpoint)
    env.close()
    return {**record(frames, curve.metrics[frames]), "eval_s": curve.eval_s}


#: rl-baselines3-zoo's tuned settings (DLR-RM/rl-baselines3-zoo, ``hyperparams/dqn.yml`` at commit
#: ce95481b and ``hyperparams/sac.yml`` at commit c94924e5), copied; ``n_timesteps`` is the zoo's own
#: budget, kept for the record: the bench trains to its budget (the zoo's schedule fractions apply to it)
ZOO: Dict[str, Dict[str, Dict[str, Any]]] = {
    "dqn_zoo": {
        "CartPole-v1": dict(n_timesteps=50_000, learning_rate=2.3e-3, batch_size=64, buffer_size=100_000,
                            learning_starts=1000, gamma=0.99, target_update_interval=10, train_freq=256,
                            gradient_steps=128, exploration_fraction=0.16, exploration_final_eps=0.04,
                            policy_kwargs=dict(net_arch=[256, 256])),
        "MountainCar-v0": dict(n_timesteps=120_000, learning_rate=4e-3, batch_size=128, buffer_size=10_000,
                               learning_starts=1000, gamma=0.98, target_update_interval=600, train_freq=16,
                               gradient_steps=8, exploration_fraction=0.2, exploration_final_eps=0.07,
                               policy_kwargs=dict(net_arch=[256, 256])),
        "Acrobot-v1": dict(n_timesteps=100_000, learning_rate=6.3e-4, batch_size=128, buffer_size=50_000,
                           learning_starts=0, gamma=0.99, target_update_interval=250, train_freq=4,
                           gradient_steps=-1, exploration_fraction=0.12, exploration_final_eps=0.1,
                           policy_kwargs=dict(net_arch=[256, 256])),
    },
    "sac_zoo": {
        "MountainCarContinuous-v0": dict(n_timesteps=50_000, learning_rate=3e-4, buffer_size=50_000, batch_size=512,
                                         ent_coef=0.1, train_freq=32, gradient_steps=32, gamma=0.9999, tau=0.01,
                                         learning_starts=0, use_sde=True,
                                         policy_kwargs=dict(log_std_init=-3.67, net_arch=[64, 64])),
        "Pendulum-v1": dict(n_timesteps=20_000, learning_rate=1e-3),
    },
}
ZOO_SOURCE = {"dqn_zoo": "rl-baselines3-zoo hyperparams/dqn.yml (DLR-RM, commit ce95481b)",
              "sac_zoo": "rl-baselines3-zoo hyperparams/sac.yml (DLR-RM, commit c94924e5)"}


def run_sb3(out: Path, task, method: str, seed: int, frames: int) -> Dict[str, Any]:
    """One SB3 run to ``frames`` with its learning curve (:data:`_common.CURVE_FRAMES`): SB3's
    defaults (``dqn``, ``sac``) or the zoo's settings (``dqn_zoo``, ``sac_zoo``, :data:`ZOO`).
    DQN's exploration schedule is a fraction of the total, so a budget is its own run, and the
    curve's points are that run's checkpoints."""
    import stable_baselines3 as sb3

    _torch_one_thread()
    clock = Clock()
    env = TimedEnv(task.make(), clock)
    algo = {"dqn": "DQN", "sac": "SAC", "dqn_zoo": "DQN", "sac_zoo": "SAC"}[method]
    zoo = dict(ZOO.get(method, {}).get(task.env_id, {}))
    if method in ZOO and not zoo:
        raise ValueError(f"{method}: the zoo has no settings for {task.env_id}")
    zoo_budget = zoo.pop("n_timesteps", None)
    model = getattr(sb3, algo)("MlpPolicy", env, seed=seed, device="cpu", verbose=0, **zoo)
    settings = {"algo": algo, "policy": "MlpPolicy",
                **({"zoo": ZOO_SOURCE[method], "zoo_n_timesteps": zoo_budget,
                    **{k: (str(v) if isinstance(v, dict) else v) for k, v in zoo.items()}} if zoo
                   else {"defaults": "SB3 2.9"})}
    checkpoints = sorted({*(c for c in CURVE_FRAMES if c <= frames), frames})
    curve = Curve(clock, checkpoints)
    rec: Dict[str, Any] = {}

    def on_checkpoint(model, done: int, elapsed: float, learned: int) -> float:
        before = curve.eval_s
        curve.record(done, lambda: eval_episodes(task.env_id, model))
        rec.update({"experience_s": clock.env_s, "learning_s": elapsed - clock.env_s,
                    "learning_cpu_s": curve.cpu[-1][1], "env_cpu_s": clock.env_cpu_s,
                    "frames_collected": int(model.num_timesteps), "frames_learned": int(learned),
                    "metrics": curve.metrics[done], **curve.upto(done), "settings": settings})
        rec["eval_s"] = curve.eval_s
        return curve.eval_s - before

    model.learn(total_timesteps=frames, callback=sb3_checkpoints(checkpoints, on_checkpoint))
    env.close()
    return rec


class D3rlpyPolicy:
    def __init__(self, algo: Any, discrete: bool) -> None:
        self.algo, self.discrete = algo, discrete

    def predict(self, obs, deterministic: bool = True):
        a = self.algo.predict(np.asarray(obs, dtype=np.float32).reshape(1, -1))[0]
        return (int(a) if self.discrete else np.asarray(a, dtype=np.float32)), None


def run_d3rlpy(out: Path, task, method: str, seed: int, frames: int) -> Dict[str, Any]:
    import d3rlpy
    from d3rlpy.dataset import MDPDataset
    from d3rlpy.preprocessing import MinMaxActionScaler

    from classic import random_data

    _torch_one_thread()
    _quiet_d3rlpy()
    data, f, timing = random_data(out, task, seed, frames)
    discrete = task.discrete
    env = task.make()
    space = env.action_space
    env.close()
    d3rlpy.seed(seed)
    if discrete:
        actions = f["action"].astype(np.int64).reshape(-1)
    else:
        actions = f["action"].astype(np.float32).reshape(len(f["action"]), -1)
    dataset = MDPDataset(f["obs"].astype(np.float32), actions, f["reward"].astype(np.float32),
                         f["terminal"].astype(np.float32), f["timeout"].astype(np.float32),
                         action_space=d3rlpy.ActionSpace.DISCRETE if discrete else d3rlpy.ActionSpace.CONTINUOUS)
    if discrete:
        config = {"bc": d3rlpy.algos.DiscreteBCConfig, "cql": d3rlpy.algos.DiscreteCQLConfig}[method]()
    else:
        scaler = MinMaxActionScaler(minimum=np.asarray(space.low), maximum=np.asarray(space.high))
        config = {"bc": d3rlpy.algos.BCConfig, "iql": d3rlpy.algos.IQLConfig,
                  "cql": d3rlpy.algos.CQLConfig}[method](action_scaler=scaler)
    algo = config.create(device="cpu:0")
    t0 = time.perf_counter()
    algo.fit(dataset, n_steps=D3RLPY_STEPS, n_steps_per_epoch=D3RLPY_STEPS, show_progress=False,
             logger_adapter=d3rlpy.logging.NoopAdapterFactory(), save_interval=10 ** 9)
    fit_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    metrics = eval_episodes(task.env_id, D3rlpyPolicy(algo, discrete))
    return {"experience_s": timing["experience_s"], "learning_s": fit_s, "eval_s": time.perf_counter() - t0,
            "frames_learned": int(len(f["reward"])), "experiences_of_cvq": len(data), "metrics": metrics,
            "settings": {"config": type(config).__name__, "defaults": "d3rlpy 2.8",
                         "gradient_steps": D3RLPY_STEPS, "action_scaler": None if discrete else "MinMax(action box)"}}
