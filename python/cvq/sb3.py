"""Stable-Baselines3's protocol for :class:`cvq.Agent`: ``predict``, ``learn`` and callbacks.

:class:`SB3Protocol` makes an agent a ``stable_baselines3.common.type_aliases.PolicyPredictor``
(``predict``) and gives it SB3's ``learn(total_timesteps)`` loop, so that ``evaluate_policy``,
the rl-zoo scripts and SB3 callbacks accept it. It learns nothing itself: its actions come from
the agent's one exploration function (``Agent._explore``, on the agent's one generator), the
env is stepped by :func:`cvq.rollout.rollout`, and each experience goes to the agent's learner;
on a plain env without a callback the same loop runs in the core (:mod:`cvq.core_loop`).
SB3 itself is needed only by SB3's own objects (``logger``, a list of callbacks).
"""
from __future__ import annotations

from typing import Any, Dict, Optional, Tuple, TypeVar

import numpy as np

from cvq import core_loop
from cvq.actions import ActionSet
from cvq.rollout import Step, env_loop, progress_bar, rollout
from cvq.errors import count

__all__ = ["SB3Protocol", "EXPLORATION_DEFAULTS"]

#: :meth:`SB3Protocol.learn`'s exploration schedule until a call sets another
EXPLORATION_DEFAULTS: Dict[str, float] = {"exploration_initial_eps": 1.0, "exploration_final_eps": 0.5,
                                          "exploration_fraction": 1.0}

_Agent = TypeVar("_Agent", bound="SB3Protocol")


class SB3Protocol:
    """The SB3 half of :class:`cvq.Agent` (a mixin: it uses the agent's learner, grids,
    ``_explore``, ``timing_spec``, ``seed`` and spaces)."""

    #: Probability of a random action in ``predict(..., deterministic=False)``: 1.0 (the
    #: paper's random exploration) until :meth:`learn` runs its schedule, then the schedule's
    #: last value (``exploration_final_eps``), as SB3's DQN does.
    exploration_rate: float = 1.0
    #: Environment frames seen by :meth:`learn` since the last call that reset the count (SB3's
    #: ``num_timesteps``); kept in the agent's file.
    num_timesteps: int = 0
    #: The frame count at which the last :meth:`learn` call was to end; its schedule runs to it.
    _total_timesteps: int = 0
    #: The schedule of the last :meth:`learn` call (kept in the agent's file, so that a loaded
    #: agent's ``learn(..., reset_num_timesteps=False)`` goes on with it); see EXPLORATION_DEFAULTS.
    exploration_schedule: Dict[str, float] = EXPLORATION_DEFAULTS
    # the agent's, for the type checker
    _actions: ActionSet
    action_space: Any

    def predict(self, observation, state=None, episode_start=None,
                deterministic: bool = True) -> Tuple[np.ndarray, None]:
        """Action(s) for one observation or a batch, in SB3's ``PolicyPredictor`` form.

        ``observation``: shape ``(n,)`` (one observation; a scalar also serves if ``n == 1``)
        or ``(n_envs, n)`` (a batch from a vector env). ``deterministic=True`` gives the greedy
        action (eq. 6-7 for ``cvq``, the nearest state's best representative action for
        ``tabular``); ``False`` the agent's exploration: a uniformly random action with
        probability :attr:`exploration_rate`, drawn per row, else the greedy one. Actions are
        never held here (no update interval is open in evaluation): every call chooses afresh.
        ``state`` and ``episode_start`` are accepted for the protocol and ignored (the policy
        has no memory). Returns ``(actions, None)``, actions of shape ``(m,)`` or
        ``(n_envs, m)`` in the action space's dtype (float32 without a space); for a Discrete
        action space int64 actions of the space, shape ``()`` or ``(n_envs,)`` (SB3's DQN's).

        Raises TypeError for a non-numeric observation and ValueError for a wrong shape or a
        value that is not finite; nothing about the agent changes then.
        """
        obs, single = _observation_batch(observation, int(self.state_grid.ndim), "predict")
        eps = 0.0 if deterministic else float(self.exploration_rate)
        actions = self._as_env_action(self._explore(obs, eps))
        return (actions[0, ...] if single else actions), None

    def _as_env_action(self, actions: np.ndarray) -> np.ndarray:
        """Actions in the action space's box and dtype (the grid's box is the space's), or a
        Discrete space's int64 actions."""
        return self._actions.to_env(actions, self._dtype())

    def learn(self: _Agent, env, total_timesteps: int, *, callback=None, reset_num_timesteps: bool = True,
              progress_bar: bool = False, exploration_fraction: Optional[float] = None,
              exploration_initial_eps: Optional[float] = None,
              exploration_final_eps: Optional[float] = None, fast: bool = True) -> _Agent:
        """The paper's loop online, SB3-style: act, step ``env``, learn at the update times.

        ``env`` is a gymnasium env or a gymnasium vector env (``gymnasium.vector.VectorEnv``,
        any autoreset mode) whose (single) observation and action spaces match the agent's.
        Each sub-env has its own open interval: its own :class:`cvq.UpdateTiming` (from the
        agent's :class:`cvq.TimingSpec`), its own held action and its own reward sum, exactly
        as :meth:`observe` does for one env. At the opening of an interval the sub-env's action
        is a uniformly random action with probability epsilon, else the greedy one (eq. 6-7);
        it is held until that sub-env's next update time, when eq. (9) learns the experience.
        With a Discrete action space the random action is a uniform integer draw (on the
        agent's one generator) and the greedy one maximises eq. (5) over the set.

        Schedule (exploration to greedy): epsilon falls linearly from
        ``exploration_initial_eps`` (1.0: the paper's random exploration) to
        ``exploration_final_eps`` over the first ``exploration_fraction`` of ``total_timesteps``,
        then stays there (the form of SB3's DQN schedule). The defaults, 1.0 to 0.5 over the
        whole budget, are gentle on purpose. They were chosen on seeds 100-107 of a 1-D walk
        task (the ``Walk`` env of ``tests/test_sb3_protocol.py``, 20k frames). There, a greedy
        phase often left the policy stalled where the blended action of eq. (6)-(7) is zero
        between two representative states whose best actions point at each other (the
        discontinuity of the authors' follow-ups). DQN's 1.0 to 0.05 over half the budget
        learned the task in 2 of 8 runs, 1.0 to 0.05 over the whole budget in 6 of 8, and this
        schedule and pure random exploration (the paper's) in 8 of 8. Q-learning is off policy:
        random actions give the table its coverage, and the greedy share gathers experience along
        the states the policy visits. :attr:`exploration_rate` holds the current epsilon
        (``predict(..., deterministic=False)`` uses it). A schedule parameter left None is the
        agent's: the last call's (kept in the agent's file), or the defaults above.

        ``total_timesteps`` counts environment frames over all sub-envs (SB3's convention; a
        vector env's reset-only steps of the ``NEXT_STEP`` autoreset mode do not count).
        ``reset_num_timesteps`` (SB3's): True (default) starts :attr:`num_timesteps` and the
        schedule from 0; False goes on from the agent's :attr:`num_timesteps` (also after
        :meth:`save` and ``load``), the schedule then running over ``num_timesteps +
        total_timesteps`` frames at the frame count reached, as SB3 does: a run stopped at frame
        t of T and continued with ``learn(env, T - t, reset_num_timesteps=False)`` explores as the
        uninterrupted run would. A call that starts from ``num_timesteps == 0`` resets the env
        with the agent's ``seed``; others reset it unseeded, continuing the env's generator.
        Intervals still open at the end are dropped, as :func:`cvq.data.collect` does.
        ``progress_bar=True`` shows a progress bar (off by default, as in SB3 and for every
        long call of the library).

        ``fast`` (default True): for a plain env without a callback, the per-frame work (the
        time to update, the epsilon-greedy draw, eq. 9 and the memory's replay) runs in the
        core (:class:`cvq.OnlineRun`, :mod:`cvq.core_loop`), one call per frame; it draws and
        learns exactly what the Python loop does, the same seed giving the same table and the
        same actions. ``fast=False``, a vector env or a ``callback`` (which sees Python state
        after every step) take the Python loop.

        ``callback`` (SB3's protocol): a callable ``callback(locals_, globals_)`` called after
        every step, where ``locals_`` holds ``self``, ``env``, ``total_timesteps`` (the
        ``num_timesteps`` at which this call ends, as in SB3), ``num_timesteps``, ``new_obs``,
        ``actions`` (the env's: ints ``(n_envs,)`` for a Discrete space), ``rewards``, ``dones``
        (per sub-env), ``infos``, ``exploration_rate`` and
        ``updates``; returning ``False`` (not merely a falsy value such as None) stops learning.
        Or an SB3 ``BaseCallback`` (or a list of them, made a ``CallbackList``): its
        ``init_callback(self)``, ``on_training_start``, ``on_step`` (False stops) and
        ``on_training_end`` are called as SB3's algorithms call them; the agent offers
        ``num_timesteps``, ``get_env()``, ``get_vec_normalize_env()`` (None), ``logger`` and
        ``save`` for them. ``CheckpointCallback``'s files (``rl_model_1000_steps.zip``) and
        ``EvalCallback``'s ``best_model`` (``best_model.npz``: the suffix added) are the
        agent's ``.npz`` archive under the name SB3 gives, and ``Agent.load`` reads them back.

        Returns the agent. Raises TypeError for a non-integer ``total_timesteps``, a callback of
        another kind, a space of another kind than the agent's (a Box observation space; a Box
        or Discrete action space) or an SB3 ``VecEnv``; ValueError for ``total_timesteps``
        < 1, a schedule parameter outside [0, 1], or spaces that do not match the agent's. All
        checks happen before the first step: a rejected call changes nothing.
        """
        total = _positive_timesteps(total_timesteps)
        given = {"exploration_initial_eps": exploration_initial_eps, "exploration_final_eps": exploration_final_eps,
                 "exploration_fraction": exploration_fraction}
        params = {k: float(self.exploration_schedule[k] if v is None else v) for k, v in given.items()}
        start = 0 if reset_num_timesteps else int(self.num_timesteps)
        schedule = _Schedule(params["exploration_initial_eps"], params["exploration_final_eps"],
                             params["exploration_fraction"], start + total)
        loop = env_loop(env)
        self._check_learn_spaces(loop.single_observation_space, loop.single_action_space)
        reporter = _LearnCallback(callback)
        self.exploration_schedule, self.num_timesteps, self._total_timesteps = params, start, start + total
        self._learn_env = loop.env_for_callbacks
        reporter.init(self)
        if fast and core_loop.serves(self, loop, reporter.active):
            core_loop.drive(self, loop, start + total, params, progress_bar)
        else:
            run = _LearnRun(self, env, start + total, reporter)
            run.drive(self._learn_steps(loop), total, schedule, progress_bar)
        self.exploration_rate = schedule(self.num_timesteps)
        return self

    def _learn_steps(self, loop: Any):
        """The rollout of :meth:`learn`: one segmenter per sub-env, epsilon-greedy actions at
        the current :attr:`exploration_rate`, the reset seeded when the count starts from 0."""
        segmenters = [self.timing_spec.segmenter(self.state_grid) for _ in range(loop.num_envs)]
        obs = loop.reset(self.seed if self.num_timesteps == 0 else None)
        return rollout(loop, obs, lambda rows: self._explore(rows, self.exploration_rate),
                       segmenters=segmenters, env_action=self._as_env_action)

    def _check_learn_spaces(self, obs_space: Any, act_space: Any) -> None:
        """The env's spaces must be the agent's: Box, same flat size, same bounds (when known);
        a Discrete action space of the same size and start for a discrete agent."""
        checks = [("observation", obs_space, self.observation_space, self.state_grid)]
        if self._actions.discrete:
            self._actions.check_env_space(act_space, self.action_space, "learn")
        else:
            checks.append(("action", act_space, self.action_space, self.action_grid))
        for what, space, mine, grid in checks:
            if not hasattr(space, "low") or not hasattr(space, "high") or not hasattr(space, "shape"):
                raise TypeError(f"learn: the env's {what} space must be a gymnasium Box, got {space!r}")
            n = int(np.prod(space.shape))
            if n != int(grid.ndim):
                raise ValueError(f"learn: the env's {what} space has shape {space.shape} but the agent's "
                                 f"{what} grid has {grid.ndim} axes")
            if mine is not None and not _same_bounds(space, mine):
                raise ValueError(f"learn: the env's {what} space {space!r} does not match the agent's {mine!r}")

    # SB3's BaseCallback asks its model for these.
    def get_env(self):
        """The env of the running (or last) :meth:`learn` call, for SB3 callbacks."""
        return getattr(self, "_learn_env", None)

    def get_vec_normalize_env(self) -> None:
        """SB3 callbacks ask for it; the agent never normalizes observations."""
        return None

    @property
    def logger(self):
        """An SB3 ``Logger`` without outputs (SB3 callbacks record to it); needs SB3."""
        if getattr(self, "_sb3_logger", None) is None:
            from stable_baselines3.common.logger import Logger

            self._sb3_logger = Logger(folder=None, output_formats=[])
        return self._sb3_logger


class _Schedule:
    """Epsilon at frame count ``done``: linear from ``initial`` to ``final`` over the first
    ``fraction`` of ``total`` frames, then ``final`` (SB3's DQN schedule)."""

    def __init__(self, initial: float, final: float, fraction: float, total: int) -> None:
        for name, v in (("exploration_initial_eps", initial), ("exploration_final_eps", final)):
            if not 0.0 <= float(v) <= 1.0:
                raise ValueError(f"learn: {name} must be in [0, 1], got {v!r}")
        if not 0.0 < float(fraction) <= 1.0:
            raise ValueError(f"learn: exploration_fraction must be in (0, 1], got {fraction!r}")
        self.initial, self.final, self.fraction, self.total = initial, final, fraction, total

    def __call__(self, done: int) -> float:
        progress = min(1.0, done / (float(self.fraction) * self.total))
        return float(self.initial + (self.final - self.initial) * progress)


class _LearnRun:
    """One :meth:`SB3Protocol.learn` call's loop: learn what each step closed, count frames,
    report to the callback."""

    def __init__(self, agent: Any, env: Any, target: int, callback: "_LearnCallback") -> None:
        self.agent, self.env, self.target, self.callback = agent, env, target, callback
        self.updates = 0

    def drive(self, steps: Any, total: int, schedule: _Schedule, bar_on: bool) -> int:
        """Step until ``total`` frames are done or the callback stops; returns the frames done."""
        agent, done = self.agent, 0
        bar = progress_bar(bar_on, total, "learn", "frame")
        self.callback.start(self.locals_(None))
        try:
            while done < total:
                agent.exploration_rate = schedule(agent.num_timesteps)
                step = next(steps)
                for _, exp, _ in step.closed:
                    agent.online.learn(agent.learner, exp)  # eq. (9) / (1), and the memory's replay
                    self.updates += 1
                n_acted = int(step.acted.sum())
                done += n_acted
                agent.num_timesteps += n_acted
                if bar is not None:
                    bar.update(n_acted)
                if self.callback.active and not self.callback.step(self.locals_(step)):
                    break
        finally:
            if bar is not None:
                bar.close()
            self.callback.end()
        return done

    def locals_(self, step: Optional[Step]) -> Dict[str, Any]:
        """The locals-like dict handed to callbacks (SB3's names where SB3 has one)."""
        out: Dict[str, Any] = {"env": self.env, "total_timesteps": self.target, "updates": self.updates}
        if step is not None:
            actions = self.agent._as_env_action(step.actions) if self.agent.discrete else step.actions
            out.update(actions=actions, rewards=step.rewards, infos=step.infos,
                       dones=(step.terminated | step.truncated) & step.acted)
        out.update({"self": self.agent, "num_timesteps": self.agent.num_timesteps,
                    "exploration_rate": self.agent.exploration_rate,
                    "new_obs": None if step is None else step.next_obs})
        return out


def _observation_batch(observation: Any, n: int, where: str) -> Tuple[np.ndarray, bool]:
    """``observation`` as a finite float64 ``(B, n)`` batch, and whether it was one row."""
    arr = np.asarray(observation)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise TypeError(f"{where}: observation must be numeric, got {type(observation).__name__} "
                        f"of dtype {arr.dtype}")
    if arr.shape in ((n,), ()) and (arr.ndim == 1 or n == 1):
        single, batch = True, arr.reshape(1, n)
    elif arr.ndim == 2 and arr.shape[1] == n and arr.shape[0] >= 1:
        single, batch = False, arr
    else:
        raise ValueError(f"{where}: observation has shape {arr.shape}; expected ({n},) for one "
                         f"observation or (n_envs, {n}) for a batch")
    batch = batch.astype(np.float64)
    bad = ~np.isfinite(batch).all(axis=1)
    if bad.any():
        raise ValueError(f"{where}: observation is not finite (NaN or inf) in rows "
                         f"{np.flatnonzero(bad).tolist()}")
    return batch, single


def _positive_timesteps(total_timesteps: Any) -> int:
    return count(total_timesteps, "total_timesteps", where="learn: total_timesteps")


def _same_bounds(a: Any, b: Any) -> bool:
    la, ha = np.asarray(a.low, dtype=np.float64).reshape(-1), np.asarray(a.high, dtype=np.float64).reshape(-1)
    lb, hb = np.asarray(b.low, dtype=np.float64).reshape(-1), np.asarray(b.high, dtype=np.float64).reshape(-1)
    return la.shape == lb.shape and bool(np.allclose(la, lb) and np.allclose(ha, hb))


class _LearnCallback:
    """SB3's two callback kinds behind one interface: a callable ``(locals_, globals_)`` whose
    ``False`` stops, or a ``BaseCallback`` (a list becomes SB3's ``CallbackList``)."""

    def __init__(self, callback: Any) -> None:
        self.fn = None
        self.sb3 = None
        if isinstance(callback, (list, tuple)):
            from stable_baselines3.common.callbacks import CallbackList

            callback = CallbackList(list(callback))
        if callback is None:
            pass
        elif hasattr(callback, "init_callback") and hasattr(callback, "on_step"):
            self.sb3 = callback
        elif callable(callback):
            self.fn = callback
        else:
            raise TypeError(f"learn: callback must be None, a callable (locals_, globals_) -> bool, or an "
                            f"SB3 BaseCallback; got {type(callback).__name__}")

    @property
    def active(self) -> bool:
        """Whether there is a callback to call after each step (without, no locals are built)."""
        return self.fn is not None or self.sb3 is not None

    def init(self, agent: Any) -> None:
        """Hand the agent to an SB3 callback (once its env and counters are set for the call)."""
        if self.sb3 is not None:
            self.sb3.init_callback(agent)

    def start(self, locals_: Dict[str, Any]) -> None:
        if self.sb3 is not None:
            self.sb3.on_training_start(locals_, globals())
            self.sb3.on_rollout_start()

    def step(self, locals_: Dict[str, Any]) -> bool:
        if self.fn is not None:
            return self.fn(locals_, globals()) is not False
        if self.sb3 is not None:
            self.sb3.update_locals(locals_)
            return bool(self.sb3.on_step())
        return True

    def end(self) -> None:
        if self.sb3 is not None:
            self.sb3.on_rollout_end()
            self.sb3.on_training_end()
