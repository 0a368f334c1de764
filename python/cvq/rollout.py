"""Stepping an environment: the one loop behind collection, online learning and evaluation.

:func:`rollout` steps a gymnasium env, or a gymnasium vector env, through a loop adapter
(:func:`env_loop`) that shows both as a batch of sub-envs. At every step each sub-env either
holds the action of its open update interval (its :class:`cvq.timing.Segmenter` says so) or
gets a new one from the action source; the frame then goes to the sub-env's segmenter, and the
experiences that closed come out with the step. Callers keep only their own bookkeeping:
:func:`cvq.data.collect` records the experiences, :meth:`cvq.Agent.learn` learns from them, and
the paper's evaluation (no segmenters: a fresh action on every frame) records the trajectory.
(:meth:`cvq.Agent.learn` on a plain env without a callback runs this loop's per-frame work in
the core instead, :mod:`cvq.core_loop`, drawing and learning the same.)

Observations come out as float64 ``(B, n)`` arrays; ``B = 1`` for a plain env.
"""
from __future__ import annotations

from typing import Any, Callable, Iterator, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from cvq.timing import Experience, Segmenter

__all__ = ["Step", "rollout", "env_loop", "SingleEnvLoop", "VectorEnvLoop"]


class Step(NamedTuple):
    """One step of every sub-env."""

    obs: np.ndarray  #: (B, n) the observations the actions were chosen on
    actions: np.ndarray  #: (B, m) the actions, as the source chose them (held ones repeated)
    final_obs: np.ndarray  #: (B, n) the observations the step led to (an episode's last one)
    next_obs: np.ndarray  #: (B, n) where the next step starts (a reset's after an episode end)
    rewards: np.ndarray  #: (B,)
    terminated: np.ndarray  #: (B,) bool
    truncated: np.ndarray  #: (B,) bool
    acted: np.ndarray  #: (B,) bool: the sub-env acted (False: the reset-only step of NEXT_STEP autoreset)
    infos: Any  #: the env's info: ``[info]`` for a plain env, the vector env's dict
    closed: List[Tuple[int, Experience, Optional[str]]]  #: (sub-env, experience, why it closed)


def _as_rows(obs: Any, rows: int) -> np.ndarray:
    return np.asarray(obs, dtype=np.float64).reshape(rows, -1)


class SingleEnvLoop:
    """One gymnasium env seen as a vector env of one: batched arrays, reset on episode end
    (with ``reset_options``; never with ``autoreset=False``, which steps on past an end)."""

    num_envs = 1

    def __init__(self, env: Any, reset_options: Optional[dict] = None, autoreset: bool = True) -> None:
        self.env = env
        self.reset_options = reset_options
        self.autoreset = autoreset
        self.single_observation_space = env.observation_space
        self.single_action_space = env.action_space
        self.env_for_callbacks = self

    def __getattr__(self, name: str) -> Any:  # SB3 callbacks may look at the training env
        return getattr(self.env, name)

    def reset(self, seed: Optional[int]) -> np.ndarray:
        obs, _ = self.env.reset(seed=seed, options=self.reset_options)
        return _as_rows(obs, 1)

    def step(self, actions: np.ndarray):
        obs, r, term, trunc, info = self.env.step(actions[0])
        final = start = _as_rows(obs, 1)
        if self.autoreset and (term or trunc):
            start = _as_rows(self.env.reset(options=self.reset_options)[0], 1)
        return (final, start, np.array([float(r)]), np.array([bool(term)]), np.array([bool(trunc)]),
                np.array([True]), [info])


class VectorEnvLoop:
    """A gymnasium vector env in any autoreset mode, as (final obs, next start obs, ...) steps."""

    def __init__(self, env: Any) -> None:
        from gymnasium.vector import AutoresetMode

        self.env = env
        self.num_envs = int(env.num_envs)
        self.single_observation_space = env.single_observation_space
        self.single_action_space = env.single_action_space
        self.env_for_callbacks = env
        mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        self.mode = mode if isinstance(mode, AutoresetMode) else AutoresetMode(mode)
        self._modes = AutoresetMode
        self._pending = np.zeros(self.num_envs, dtype=bool)  # NEXT_STEP: this step only resets

    def reset(self, seed: Optional[int]) -> np.ndarray:
        obs, _ = self.env.reset(seed=seed)
        self._pending[:] = False
        return _as_rows(obs, self.num_envs)

    def step(self, actions: np.ndarray):
        obs, r, term, trunc, info = self.env.step(actions)
        start = _as_rows(obs, self.num_envs)
        final = start.copy()
        term, trunc = np.asarray(term, dtype=bool), np.asarray(trunc, dtype=bool)
        acted = ~self._pending
        done = (term | trunc) & acted
        if self.mode == self._modes.NEXT_STEP:
            self._pending = done.copy()
        elif self.mode == self._modes.SAME_STEP:
            for i in np.flatnonzero(done):
                final[i] = np.asarray(info["final_obs"][i], dtype=np.float64).reshape(-1)
        elif done.any():  # DISABLED: reset the finished sub-envs ourselves
            start = _as_rows(self.env.reset(options={"reset_mask": done})[0], self.num_envs)
        return final, start, np.asarray(r, dtype=np.float64), term, trunc, acted, info


def env_loop(env: Any, where: str = "learn"):
    """The right loop for ``env``; TypeError (prefixed ``where``) for what cannot be driven."""
    if hasattr(env, "num_envs") and hasattr(env, "single_observation_space"):
        return VectorEnvLoop(env)
    if hasattr(env, "num_envs") and hasattr(env, "step_async"):
        raise TypeError(f"{where}: an SB3 VecEnv is not supported; pass the gymnasium env or a gymnasium "
                        "vector env (gymnasium.vector.SyncVectorEnv / AsyncVectorEnv)")
    if not (hasattr(env, "reset") and hasattr(env, "step") and hasattr(env, "observation_space")):
        raise TypeError(f"{where}: env must be a gymnasium env or vector env, got {type(env).__name__}")
    return SingleEnvLoop(env)


def _actions(segmenters: Optional[Sequence[Segmenter]], obs: np.ndarray,
             choose: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """Per sub-env: the held action while its interval is open, else a new one from ``choose``
    (called on the rows that need one, and not at all when none does)."""
    if segmenters is None:
        return choose(obs)
    held = [s.held_action for s in segmenters]
    # Python's all() on the list, not numpy on a bool array: this runs on every frame
    if all(h is None for h in held):
        return np.asarray(choose(obs), dtype=np.float64)
    if all(h is not None for h in held):
        return np.array(held, dtype=np.float64)
    fresh = np.array([h is None for h in held])
    actions = np.empty((len(held), len(next(h for h in held if h is not None))))
    actions[fresh] = choose(obs[fresh])
    for i in np.flatnonzero(~fresh):
        actions[i] = held[i]
    return actions


def rollout(loop: Any, obs: np.ndarray, choose: Callable[[np.ndarray], np.ndarray], *,
            segmenters: Optional[Sequence[Segmenter]] = None,
            env_action: Optional[Callable[[np.ndarray], np.ndarray]] = None) -> Iterator[Step]:
    """Step ``loop`` (from :func:`env_loop`, already reset to ``obs``) for as long as the caller
    iterates.

    ``choose(obs_rows) -> actions`` gives the actions of the sub-envs that need a new one (all
    of them on every step without ``segmenters``). With ``segmenters`` (one per sub-env) a
    sub-env holds its action until its next update time, each frame it acted on goes to its segmenter,
    and an episode end drops its open interval. ``env_action`` turns the chosen actions into the
    env's (e.g. its dtype); the segmenters keep the chosen ones. Each step is computed when the
    caller asks for it, so whatever the caller does between two steps (push the ball, change
    the exploration rate) acts before the next action is chosen.
    """
    while True:
        actions = _actions(segmenters, obs, choose)
        final, start, rewards, terms, truncs, acted, infos = loop.step(
            actions if env_action is None else env_action(actions))
        closed: List[Tuple[int, Experience, Optional[str]]] = []
        if segmenters is not None:
            # Python floats and bools of the few sub-envs (the values the segmenters would
            # convert them to) instead of indexing numpy arrays per element
            for i, (seg, stepped, r, term, trunc) in enumerate(zip(
                    segmenters, acted.tolist(), rewards.tolist(), terms.tolist(), truncs.tolist())):
                if not stepped:
                    continue
                exp = seg.step(obs[i], actions[i], r, final[i], term, trunc)
                if exp is not None:
                    closed.append((i, exp, seg.last_reason))
                if term or trunc:
                    seg.reset()
        yield Step(obs, actions, final, start, rewards, terms, truncs, acted, infos, closed)
        obs = start


def progress_bar(on: bool, total: int, desc: str, unit: str):
    """A tqdm bar (on stderr, gone when done) when ``on``, else None."""
    if not on:
        return None
    from tqdm.auto import tqdm  # type: ignore[import-untyped]

    return tqdm(total=total, desc=desc, unit=unit, mininterval=0.5, leave=False)
