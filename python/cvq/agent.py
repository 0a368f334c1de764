"""A continuous valued Q-learning agent for any gymnasium task with Box observations (and Box or
Discrete actions).

The agent owns a learner from the Rust core (:class:`cvq.ContinuousQ`, paper eq. 2-9, or
:class:`cvq.TabularQ`, eq. 1) on grids built from the spaces, the time to update of section
3.3 (:class:`cvq.TimingSpec`, building :class:`cvq.UpdateTiming`) for online learning, and the
one random generator that explores. It implements no learning equation itself; SB3's
``predict``/``learn`` protocol comes from :class:`cvq.sb3.SB3Protocol`.

Example::

    import gymnasium as gym
    import cvq

    env = gym.make("Pendulum-v1")
    agent = cvq.Agent(env, state_num=9, action_num=5, gamma=0.95, timing=False, seed=0)
    data = cvq.data.collect(env, 50_000, seed=0, timing=False)   # random exploration
    agent.fit(data)                                              # offline replay
    obs, _ = env.reset(seed=1)
    action = agent.act(obs)                                      # greedy, eq. 6-7

Online learning (the paper's loop)::

    obs, _ = env.reset(seed=0)
    for t in range(10_000):
        action = agent.act(obs, explore=True)       # held until the next update time
        next_obs, r, term, trunc, _ = env.step(action)
        agent.observe(obs, action, r, next_obs, term, trunc)
        obs = env.reset()[0] if term or trunc else next_obs
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, Optional, Sequence, Type, TypeVar, Union

import numpy as np

from cvq import _core, persist, saved_spaces
from cvq import refinement
from cvq.actions import ActionSet
from cvq.data import np_random
from cvq.errors import finite_number, finite_row
from cvq.online import OnlineOptions
from cvq.replay import anneal, fit_until_stable
from cvq.sb3 import EXPLORATION_DEFAULTS, SB3Protocol
from cvq.space_grids import Interpolation, action_set, observation_grid, spaces_of
from cvq.timing import TimingSpec

__all__ = ["Agent"]

#: the agent's ``method`` names and the core's learners behind them
LEARNERS = {"cvq": _core.ContinuousQ, "tabular": _core.TabularQ}
_Self = TypeVar("_Self", bound="Agent")


class Agent(SB3Protocol):
    """Q-learning agent on a grid over a gymnasium ``Box`` observation space, with a ``Box`` or
    ``Discrete`` action space.

    Parameters
    ----------
    observation_space, action_space
        gymnasium spaces, or an env (or vector env) alone: ``cvq.Agent(env)`` takes its spaces.
        Observations: a 1-D ``Box``. Actions: a 1-D ``Box`` (a grid of ``action_num`` points per
        axis) or a ``Discrete(n, start)`` (the set of its ``n`` actions, :meth:`cvq.Grid.discrete`:
        the greedy action is then the action maximising the interpolated Q, eq. 5, and actions
        are ints). Other spaces (``Dict``, ``MultiDiscrete``, ...) are a ValueError.
    state_num, action_num
        Representative points per axis (an int for all axes or one per axis), the paper's 9 and 5
        (``action_num`` defaults to 5; with a Discrete action space it is a ValueError).
    method
        ``"cvq"``: :class:`cvq.ContinuousQ` (continuous valued Q-learning, eq. 2-9);
        ``"tabular"``: :class:`cvq.TabularQ` (standard Q-learning on the nearest vertices, eq. 1).
    alpha, gamma
        Learning rate and discount factor (paper: 0.2 and 0.9). ``gamma`` discounts once per
        experience, i.e. once per update interval.
    seed
        Seeds the agent's generator (``np_random``, made as gymnasium makes an env's), which
        draws every random action and exploration coin; same seed, same run.
    timing
        The time to update for online learning (:meth:`observe`, :meth:`learn`): a
        :class:`cvq.TimingSpec`, or ``True`` (the paper's update times, section 3.3: the action
        chosen at the start of an interval is held until the next update) / ``False`` (update
        and choose a new action on every step).
    timeout, hysteresis, same_vertex
        Shorthand for the fields of the :class:`cvq.TimingSpec` built from ``timing=True/False``
        (None: the spec's default); not allowed beside a spec.
    observation_low, observation_high, action_low, action_high
        Override the spaces' bounds for the grids, one value per axis (the bounds alone serve
        without a space; not with a Discrete action space).
    interpolation
        The state grid's contribution values: ``"multilinear"`` (eq. 2-3, the paper's: the 2^n
        vertices of the hyper cube holding x) or ``"simplex"`` (the n + 1 vertices of the Kuhn
        triangulation's simplex holding x, cheaper for many axes; see :class:`cvq.Grid`).
    memory_size, replays
        Online learning's memory (:mod:`cvq.online`): the last ``memory_size`` experiences are
        kept in a :class:`cvq.Memory`, and each update of :meth:`observe` / :meth:`learn`
        learns the new experience, stores it, then replays ``replays`` stored ones drawn
        uniformly (Dyna-style), in the core. 0 and 0 (default): no memory, the paper's loop.
        Saved with the agent, memory included.
    initial_q
        Every entry of the table starts at this value (default 0). An optimistic value, an
        upper bound on Q (:func:`cvq.online.optimistic_q` from the reward's bound and gamma),
        makes untried actions look best until tried: exploration that reaches sparse goals.

    Unbounded observations (e.g. CartPole-v1's velocities, axes 1 and 3): a grid needs a finite
    box, so pass bounds for every axis, e.g. ``observation_low=[-2.4, -3, -0.21, -3.5]`` and
    ``observation_high=[2.4, 3, 0.21, 3.5]``: the range the task visits (CartPole ends an
    episode past x = 2.4 or an angle of 0.21; 20k frames of random actions keep the velocities
    below 2.5 and 3). Inputs outside the box are clamped to it: an observation
    beyond a bound gets the contribution values of its projection on the box's boundary
    (eq. 2-3 there), for learning, acting and the time to update alike.

    Rewards inside an update interval are **summed** (not discounted per frame): the interval
    is one decision step, discounted once by ``gamma`` (see :mod:`cvq.data`).
    """

    def __init__(self, observation_space=None, action_space=None, state_num: Union[int, Sequence[int]] = 9,
                 action_num: Union[int, Sequence[int], None] = None, method: str = "cvq", alpha: float = 0.2,
                 gamma: float = 0.9, seed: Optional[int] = None, timing: Union[bool, TimingSpec] = True,
                 timeout: Optional[int] = None, hysteresis: Optional[float] = None,
                 same_vertex: Optional[bool] = None, *, observation_low=None, observation_high=None,
                 action_low=None, action_high=None, interpolation: Interpolation = "multilinear",
                 memory_size: int = 0, replays: int = 0, initial_q: Optional[float] = None):
        observation_space, action_space = spaces_of(observation_space, action_space)
        if method not in LEARNERS:
            raise ValueError(f"method must be one of {tuple(LEARNERS)}, got {method!r}")
        if observation_space is None and (observation_low is None or observation_high is None):
            raise ValueError("observation_space is required (or an env, or observation_low and observation_high)")
        if action_space is None and (action_low is None or action_high is None):
            raise ValueError("action_space is required (or an env, or action_low and action_high)")
        spec = TimingSpec.of(timing, timeout, hysteresis, same_vertex)
        states = observation_grid(observation_space, observation_low, observation_high, state_num, interpolation)
        actions = action_set(action_space, action_low, action_high, action_num)
        learner = LEARNERS[method](states, actions.grid, alpha=alpha, gamma=gamma)
        if initial_q is not None:
            learner.q = np.full_like(learner.q, finite_number(initial_q, "initial_q"))
        self._setup(learner, method, seed, spec, actions.start)
        self.online = OnlineOptions(learner, memory_size, replays, self._memory_seed())
        self.observation_space = observation_space
        self.action_space = action_space

    def _attach(self, learner: Any, spec: TimingSpec) -> None:
        """Use ``learner``, with a fresh time to update of ``spec`` on its state grid."""
        self.learner, self.timing_spec = learner, spec
        self._segmenter = spec.segmenter(learner.state_grid)

    def _setup(self, learner: Any, method: str, seed: Optional[int], spec: TimingSpec,
               action_start: int = 0) -> None:
        self.method = method
        self.np_random = np_random(seed)
        self.seed = None if seed is None else int(seed)
        self._attach(learner, spec)
        self._actions = ActionSet(learner.action_grid, action_start)
        self.history: Dict[str, Any] = {}
        self.observation_space = None
        self.action_space = None
        self.online = OnlineOptions(learner, 0, 0, 0)

    def _memory_seed(self) -> int:
        """The memory's seed: the agent's (mod 2**64), or a draw of its generator without one."""
        if self.seed is not None:
            return self.seed % 2 ** 64
        return int(self.np_random.integers(2 ** 63))

    state_grid = property(lambda self: self.learner.state_grid, doc="The learner's state grid.")
    action_grid = property(lambda self: self.learner.action_grid, doc="The learner's action grid.")
    state_num = property(lambda self: list(self.state_grid.shape), doc="State points per axis.")
    action_num = property(lambda self: list(self.action_grid.shape),
                          doc="Action points per axis (``[n]`` for a Discrete action space).")
    discrete = property(lambda self: self._actions.discrete, doc="Whether the actions are a discrete set.")
    interpolation = property(lambda self: self.state_grid.interpolation,
                             doc="The state grid's interpolation (``\"multilinear\"`` or ``\"simplex\"``).")
    alpha = property(lambda self: self.learner.alpha, doc="The learning rate.")
    gamma = property(lambda self: self.learner.gamma, doc="The discount factor.")
    q = property(lambda self: self.learner.q, doc="The learner's table Q (states x actions).")
    timing = property(lambda self: self.timing_spec.enabled, doc="Whether updates wait for the update times.")
    timeout = property(lambda self: self.timing_spec.timeout, doc="The time to update's timeout (frames).")
    hysteresis = property(lambda self: self.timing_spec.hysteresis, doc="The time to update's hysteresis.")
    same_vertex = property(lambda self: self.timing_spec.same_vertex, doc="The time to update's same_vertex.")
    memory = property(lambda self: self.online.memory, doc="The online memory (a :class:`cvq.Memory`), or None.")
    memory_size = property(lambda self: self.online.memory_size, doc="Experiences the memory keeps (0: none).")
    replays = property(lambda self: self.online.replays, doc="Stored experiences replayed per update.")

    def __repr__(self) -> str:
        interpolation = "" if self.interpolation == "multilinear" else f", interpolation={self.interpolation!r}"
        return (f"Agent(method={self.method!r}, state_num={self.state_num}, {self._actions!r}, "
                f"alpha={self.alpha:g}, gamma={self.gamma:g}, seed={self.seed}, timing={self.timing_spec}"
                f"{interpolation})")

    def _dtype(self):
        default = np.int64 if self.discrete else np.float32
        return getattr(self.action_space, "dtype", default) or default

    # -- acting -------------------------------------------------------------------------
    def _random_action(self, size: Optional[int] = None) -> np.ndarray:
        """Uniform random actions in the action grid's box (the paper explores at random), or
        uniform random indices of a discrete set: ``(m,)`` for ``size=None``, else
        ``(size, m)``. Every random action comes from here."""
        return self._actions.random(self.np_random, size)

    def _explore(self, obs: np.ndarray, eps: float) -> np.ndarray:
        """The agent's exploration, for a ``(B, n)`` batch: each row a uniformly random action
        with probability ``eps`` (one coin per row, drawn only when 0 < eps < 1), else the
        greedy one (eq. 6-7). :meth:`act`, :meth:`predict` and :meth:`learn` all choose here.
        Returns ``(B, m)`` float64 (a discrete set's indices as ``(B, 1)``)."""
        if eps <= 0.0:
            random_rows = np.zeros(len(obs), dtype=bool)
        elif eps >= 1.0:
            random_rows = np.ones(len(obs), dtype=bool)
        else:
            random_rows = self.np_random.random(len(obs)) < eps
        actions = np.empty((len(obs), int(self.action_grid.ndim)))
        if (~random_rows).any():
            rows = obs[~random_rows]
            greedy = self.learner.greedy_action(rows)  # eq. (6)-(7); a discrete set's indices
            actions[~random_rows] = np.asarray(greedy, dtype=np.float64).reshape(len(rows), -1)
        if random_rows.any():
            actions[random_rows] = self._random_action(int(random_rows.sum()))
        return actions

    def act(self, obs, explore: Union[bool, float] = False) -> np.ndarray:
        """Action for observation ``obs``: shape ``(m,)`` in the action space's dtype, or for a
        Discrete action space a 0-d int64 array (an action of the space, ``start`` included).

        ``explore=False``: the greedy action (eq. 6-7 for ``cvq``: the contribution-weighted
        mix of the representative states' best representative actions; on a discrete set the
        action maximising eq. 5, ``argmax_j sum_i w_i Q_ij``; for ``tabular`` the nearest
        state's best representative action). ``explore=True``: a uniformly random action
        (the paper's exploration). A float in [0, 1] is the probability of a random action
        (epsilon-greedy).

        While an online update interval is open (``timing`` enabled and :meth:`observe` called
        since the last update time), the action chosen at the start of the interval is returned
        again: the action is held until the next update time. Without :meth:`observe` calls
        (pure evaluation) a fresh action is chosen on every call.
        """
        held = self._segmenter.held_action if self.timing else None
        if held is not None:
            return self._actions.one_to_env(held, self._dtype())
        eps = float(explore)
        if not 0.0 <= eps <= 1.0:
            raise ValueError(f"explore must be a bool or a probability in [0, 1], got {explore!r}")
        row = np.asarray(obs, dtype=np.float64).reshape(1, -1)
        return self._actions.one_to_env(self._explore(row, eps)[0], self._dtype())

    def greedy(self, obs_batch) -> np.ndarray:
        """Greedy actions for a batch of observations (B, n) -> (B, m) float64; for a Discrete
        action space (B,) int64 actions of the space."""
        actions = np.asarray(self.learner.greedy_action(np.atleast_2d(np.asarray(obs_batch, dtype=np.float64))))
        return actions + self._actions.start if self.discrete else actions

    # -- online learning --------------------------------------------------------------------
    def observe(self, obs, action, reward, next_obs, terminated: bool, truncated: bool = False) -> Optional[float]:
        """Record one environment step; update the learner when an update time is reached.

        With ``timing`` enabled the experience is (x at the last update, the action held since,
        the sum of the rewards since, x now, terminated), and an update happens at the update
        times of :class:`cvq.UpdateTiming` (a peak of the dominant contribution value, a
        timeout, or the episode's end). Without, every step is an experience.
        A ``truncated`` step ends the interval without marking it terminal (the learner
        bootstraps). Returns the TD error of the update, or None when no update happened.
        With a Discrete action space ``action`` is the env's action (an int).

        Every argument is checked before anything is recorded: an observation that is not ``n``
        finite numbers, an action that is not ``m`` finite numbers (or not an action of the
        Discrete space), or a reward that is not one finite number is a :class:`cvq.ArgumentError`
        naming it (``obs``, ``next_obs``, ``action``, ``reward``; TypeError for a value that is
        not numeric), and the agent is unchanged: the open interval, its held action and the table.
        """
        n = int(self.state_grid.ndim)
        obs, next_obs = finite_row(obs, n, "obs"), finite_row(next_obs, n, "next_obs")
        action = self._actions.from_env(action, "action")
        reward = finite_number(reward, "reward")
        exp = self._segmenter.step(obs, action, reward, next_obs, terminated, truncated)
        return None if exp is None else self.online.learn(self.learner, exp)  # eq. (9) / (1)

    def end_episode(self) -> None:
        """Drop the open interval without learning from it (e.g. after an external reset)."""
        self._segmenter.reset()

    # -- offline learning -----------------------------------------------------------------
    def fit(self, data, *, max_sweeps: int = 300, patience: int = 5, min_sweeps: int = 1,
            shuffle: Optional[int] = None, until_stable: bool = True, progress: bool = False) -> Dict[str, Any]:
        """Replay a fixed data set offline until the greedy policy stops changing.

        ``data``: a :class:`cvq.data.Dataset`, or a tuple ``(X, U, R, X_next, terminal)``; with
        a Discrete action space ``U`` holds the env's actions (``(K, 1)`` or ``(K,)`` ints).
        One sweep is one pass over the data set (the core's ``fit(..., epochs=1)``), in the
        recorded order when ``shuffle`` is None, else in a permutation seeded by ``shuffle + sweep``.
        After each sweep the policy snapshot ``greedy_indices()`` (the best representative
        action of every representative state) is compared with the previous one; training stops
        once it has not changed for ``patience`` consecutive sweeps (``until_stable``), or after
        ``max_sweeps``. Returns (and stores in ``self.history``) a dict with ``sweeps``,
        ``converged``, ``td`` (mean |TD error| per sweep) and ``changed`` (representative states
        whose best action changed, per sweep).
        """
        refined = self.history.get("refine")
        self.history = fit_until_stable(self.learner, self._actions.learner_data(data), max_sweeps=max_sweeps,
                                        patience=patience, min_sweeps=min_sweeps, shuffle=shuffle,
                                        until_stable=until_stable, progress=progress, desc=f"fit {self.method}")
        if refined is not None:  # the grid is still the refined one: keep how it came about
            self.history["refine"] = refined
        return self.history

    def anneal(self, data, *, halvings: int = 3, every: int = 10, tail: int = 20,
               shuffle: Optional[int] = None, progress: bool = False) -> Dict[str, Any]:
        """Continue the replay of ``data`` (after :meth:`fit`) with alpha halved every ``every``
        sweeps, ``halvings`` times, then ``tail`` sweeps at the last alpha, so that each entry of
        the table settles on the mean of its targets rather than its last few; alpha is
        restored afterwards. See :func:`cvq.replay.anneal`. Stored as ``history["anneal"]``."""
        h = anneal(self.learner, self._actions.learner_data(data), halvings=halvings, every=every,
                   tail=tail, shuffle=shuffle, progress=progress, desc=f"anneal {self.method}")
        self.history["anneal"] = h
        return h

    def refine(self, data, *, rounds: int = refinement.ROUNDS, min_experiences: int = refinement.MIN_EXPERIENCES,
               threshold: float = refinement.THRESHOLD, max_vertices: Optional[int] = None,
               max_sweeps: int = 300, patience: int = 5, shuffle: Optional[int] = None,
               progress: bool = False) -> Dict[str, Any]:
        """Refine the state grid where the greedy action is discontinuous (Takeda et al. 2000,
        2001), fitting on ``data`` before and after each round; see :func:`cvq.refinement.refine`.

        Each round measures the table (neighbouring representative states whose greedy actions
        are at least ``threshold`` apart, in [0, 1]), inserts breakpoints in those cells where
        every new cell keeps at least ``min_experiences`` of the data's start states, carries
        the table over by eq. (5) and refits, until nothing qualifies or ``rounds`` are spent
        (``max_vertices`` caps the grid; by default 4 times its vertices). The time to update
        is rebuilt on the new grid, and an open online update interval is dropped (as
        :meth:`end_episode` does). Cells outside the data's support (holding fewer than
        ``min_experiences`` before) may be divided too; a supported cell is never made thin.
        Returns (and stores in ``self.history``) the last fit's history, with ``refine``:
        ``grids`` (breakpoints per axis, per round), ``rounds`` (what each round found and
        inserted, and why), ``sweeps`` and ``converged`` (per fit) and ``stopped``. A later
        :meth:`fit` keeps ``refine``; a second ``refine`` starts from the refined grid (and its
        default ``max_vertices`` from its vertices). A simplex state grid stays simplex. With a
        Discrete action space any two different greedy actions are 1 apart (every change of
        action is a discontinuity for a ``threshold`` in (0, 1]).

        Raises:
            ValueError: ``rounds < 0``, a negative or NaN ``threshold``, ``min_experiences < 1``,
                an empty or malformed data set, or one of another dimension; the agent is unchanged.
            TypeError: data that are not numeric; the agent is unchanged.
        """
        learner, history = refinement.refine(self.learner, self._actions.learner_data(data), rounds=rounds,
                                             threshold=threshold, min_experiences=min_experiences,
                                             max_vertices=max_vertices, max_sweeps=max_sweeps,
                                             patience=patience, shuffle=shuffle, progress=progress)
        self._attach(learner, self.timing_spec)
        fits = history.pop("fits")
        history["grids"] = [[p.tolist() for p in g.points] for g in history["grids"]]
        self.history = {**fits[-1], "refine": history}
        return self.history

    def refine_around(self, center: Union[Sequence[float], np.ndarray],
                      half_width: Union[float, Sequence[float], np.ndarray]) -> _core.Grid:
        """Add breakpoints to the state grid at ``center +- half_width`` on every axis (see
        :func:`cvq.refinement.refine_around`), e.g. around a goal with its tolerance, so that the
        experiences inside that box update only the box's representative states. The table is
        carried over by eq. (5) (exact on the vertices both grids share; zeros stay zeros before
        any fit), and the time to update is rebuilt on the new grid (an open online interval is
        dropped). Returns the new state grid.

        Raises:
            ValueError: ``center`` not one finite number per state axis, a ``half_width`` that is
                not positive, or a breakpoint outside the grid; the agent is unchanged.
        """
        grid = refinement.refine_around(self.state_grid, center, half_width)
        self._attach(refinement.transfer(self.learner, grid), self.timing_spec)
        return grid

    # -- persistence ------------------------------------------------------------------------
    def __getstate__(self) -> Dict[str, Any]:
        """The agent's settings (JSON: its spaces, a Box's or a Discrete's, and SB3's counters
        ``num_timesteps`` and the exploration schedule among them), its generator's state and
        its learner's state under ``learner/`` (see :mod:`cvq.persist`)."""
        settings = {"method": self.method, "seed": self.seed, "timing": self.timing,
                    "timeout": self.timeout, "hysteresis": self.hysteresis,
                    "same_vertex": self.same_vertex, "history": self.history,
                    "np_random": self.np_random.bit_generator.state,
                    "observation_space": saved_spaces.describe(self.observation_space),
                    "action_space": saved_spaces.describe(self.action_space),
                    "num_timesteps": int(self.num_timesteps), "total_timesteps": int(self._total_timesteps),
                    "exploration_rate": float(self.exploration_rate),
                    "exploration_schedule": dict(self.exploration_schedule), **self.online.settings()}
        if self._actions.start:  # a Discrete(n, start) space: the env's actions are index + start
            settings["action_start"] = self._actions.start
        state: Dict[str, Any] = {"settings": persist.to_json(settings)}
        state.update({f"learner/{k}": v for k, v in self.learner.__getstate__().items()})
        state.update(self.online.state())
        return state

    @classmethod
    def from_state(cls: Type[_Self], state: Dict[str, Any]) -> _Self:
        """Rebuild an agent from :meth:`__getstate__`'s dict (ValueError if it is damaged)."""
        settings = persist.state_json(state, "settings")
        learner = _core.QLearner.from_state(
            {k[len("learner/"):]: v for k, v in state.items() if k.startswith("learner/")})
        try:
            method = settings["method"]
            if not isinstance(learner, LEARNERS[method]):
                raise ValueError(f"its method {method!r} does not match its {type(learner).__name__}")
            self = cls.__new__(cls)
            spec = TimingSpec(settings["timing"], settings["timeout"], settings["hysteresis"],
                              settings["same_vertex"])
            self._setup(learner, method, settings["seed"], spec, int(settings.get("action_start", 0)))
            # files saved before the spaces and SB3's counters were kept load with none
            self.observation_space = saved_spaces.rebuild(settings.get("observation_space"))
            self.action_space = saved_spaces.rebuild(settings.get("action_space"))
            self.num_timesteps = int(settings.get("num_timesteps", 0))
            self._total_timesteps = int(settings.get("total_timesteps", 0))
            self.exploration_rate = float(settings.get("exploration_rate", SB3Protocol.exploration_rate))
            self.exploration_schedule = {k: float(v) for k, v in
                                         settings.get("exploration_schedule", EXPLORATION_DEFAULTS).items()}
            self.online = OnlineOptions.from_state(learner, settings, state)
        except (KeyError, TypeError, AttributeError) as e:
            raise ValueError(f"settings: damaged ({e!r})") from None
        self.history = settings.get("history", {})
        if "np_random" in settings:  # format-1 files keep no generator state
            self.np_random.bit_generator.state = settings["np_random"]
        return self

    def __reduce__(self):
        # pickle and copy keep what a file does not: the open update interval, and spaces of
        # kinds a file does not describe
        live = {"observation_space": self.observation_space, "action_space": self.action_space,
                "_segmenter": self._segmenter}
        return (type(self).from_state, (self.__getstate__(),), live)

    def save(self, path: Union[str, Path]) -> Path:
        """Save the agent as one ``.npz`` archive and return its path: ``path`` as given when it
        has a suffix (``agent.npz``, or SB3's ``rl_model_1000_steps.zip``: the same archive under
        the name given), with ``.npz`` added when it has none (see :func:`cvq.persist.npz_path`).
        Parent folders are created; the file gets the umask's mode, as a plain ``open`` would."""
        return persist.save(self, path)

    @classmethod
    def load(cls: Type[_Self], path: Union[str, Path], env: Any = None, *, observation_space: Any = None,
             action_space: Any = None) -> _Self:
        """Load an agent written by :meth:`save` (SB3's ``load(path, env=None)``): the agent as it
        was saved, its spaces, ``num_timesteps`` and exploration schedule included, so that
        ``learn(env, n, reset_num_timesteps=False)`` goes on where it stopped.

        ``env`` (an env or a vector env), or ``observation_space`` and ``action_space``: checked
        against the spaces saved with the agent (another kind of space is a TypeError, another
        shape, bounds, dtype or Discrete size a ValueError), then the agent's. An agent saved
        without spaces (built from bounds, or by cvq 0.3 and before) takes the given ones if they
        fit its grids. Raises FileNotFoundError for no file and :class:`cvq.ArgumentError` (a
        ValueError) for a foreign or damaged one."""
        if env is not None and (observation_space is not None or action_space is not None):
            raise TypeError("load: pass an env, or observation_space and action_space, not both")
        if env is not None and not (hasattr(env, "observation_space") or hasattr(env, "single_observation_space")):
            raise TypeError(f"load: env must be a gymnasium env or vector env, got {type(env).__name__}")
        if env is not None:
            observation_space, action_space = spaces_of(env, None)
        self = persist.load(path, expect=cls)
        self._take_spaces(observation_space, action_space, "load")
        return self

    def _take_spaces(self, observation_space: Any, action_space: Any, where: str) -> None:
        """Use the given spaces (None: keep the agent's) once they match the saved ones, or the
        grids when none was saved (see :func:`cvq.saved_spaces.check_given`)."""
        saved_spaces.check_given(observation_space, self.observation_space, self.state_grid, "observation", where)
        if action_space is not None and self.action_space is None:
            self._actions.check_space(action_space, f"{where}: action_space")
        if not self.discrete:
            saved_spaces.check_given(action_space, self.action_space, self.action_grid, "action", where)
        elif self.action_space is not None and action_space is not None:
            saved_spaces.check_same(action_space, self.action_space, "action", where)
        self.observation_space = self.observation_space if observation_space is None else observation_space
        self.action_space = self.action_space if action_space is None else action_space


persist.register("cvq.agent", Agent, "cvq agent")
