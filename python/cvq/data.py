"""Experience data: random-action collection and the :class:`Dataset` file format.

An *experience* (paper, section 3.3) is one interval between two update times::

    (x at the last update, the action held since then, the reward accumulated, x now, terminal)

:func:`collect` drives an environment with random actions held until the next update time (the
paper's exploration; the intervals are cut by :class:`cvq.timing.Segmenter`, stepped by
:func:`cvq.rollout.rollout`) and returns a :class:`Dataset`; ``Dataset.save``/``Dataset.load``
store it as a ``.npz`` file (see :mod:`cvq.persist`).

Reward over an interval: the **sum** of the per-frame rewards, not discounted inside the
interval. The learner discounts by ``gamma`` once per experience (paper: eq. 9 with a fixed
``gamma``), i.e. one interval is one decision step. For BallChase-v0 the only non-zero reward
arrives on goal frames: with the default ``terminate_on_goal=True`` that is the one terminal
frame, so sum and frame-discounted sum differ only by that factor; with
``terminate_on_goal=False`` an interval spent at the goal collects 1 per goal frame.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Optional, Sequence, Tuple, Union

import numpy as np
from gymnasium.utils import seeding

from cvq import persist
from cvq.actions import ActionSet, discrete_space_action_set, is_discrete_space
from cvq.collection import EXPLORE_MODES, CollectionSpec, recommended
from cvq.rollout import progress_bar
from cvq.timing import Experience, Segmenter, TimingSpec

__all__ = ["Dataset", "Segmenter", "TimingSpec", "Experience", "CollectionSpec", "collect", "np_random",
           "box_bounds", "EXPLORE_MODES"]


def np_random(seed: Optional[int]) -> np.random.Generator:
    """The generator of an agent or a collector, made as gymnasium makes an env's
    (``gymnasium.utils.seeding.np_random``); ``seed`` is None or an int >= 0."""
    if seed is not None and (isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer))):
        raise TypeError(f"seed must be an int or None, got {type(seed).__name__} {seed!r}")
    if seed is not None and seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    return seeding.np_random(None if seed is None else int(seed))[0]

@dataclass
class Dataset:
    """A set of experiences ``(x, u, r, x_next, terminal)`` with the episode each came from.

    Arrays: ``x`` (K, n) float64, ``u`` (K, m) float64, ``r`` (K,) float64, ``x_next`` (K, n)
    float64, ``terminal`` (K,) bool, ``episode`` (K,) int64. ``meta`` is a JSON-able dict
    (seed, environment, timing parameters, frame and episode counts, ...).
    """

    x: np.ndarray
    u: np.ndarray
    r: np.ndarray
    x_next: np.ndarray
    terminal: np.ndarray
    episode: np.ndarray
    meta: Dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.x = np.asarray(self.x, dtype=np.float64)
        self.u = np.asarray(self.u, dtype=np.float64)
        self.r = np.asarray(self.r, dtype=np.float64).reshape(-1)
        self.x_next = np.asarray(self.x_next, dtype=np.float64)
        self.terminal = np.asarray(self.terminal, dtype=bool).reshape(-1)
        self.episode = np.asarray(self.episode, dtype=np.int64).reshape(-1)
        k = len(self.r)
        if self.x.ndim != 2 or self.x_next.shape != self.x.shape or len(self.x) != k:
            raise ValueError(f"Dataset: x and x_next must both be (K, n) with K = len(r) = {k}; "
                             f"got {self.x.shape} and {self.x_next.shape}")
        if self.u.ndim != 2 or len(self.u) != k:
            raise ValueError(f"Dataset: u must be (K, m) with K = {k}; got {self.u.shape}")
        if len(self.terminal) != k or len(self.episode) != k:
            raise ValueError(f"Dataset: terminal and episode must have length {k}")

    def __len__(self) -> int:
        return len(self.r)

    def arrays(self):
        """``(x, u, r, x_next, terminal)``, the arguments of the learners' ``fit``."""
        return self.x, self.u, self.r, self.x_next, self.terminal

    def __repr__(self) -> str:
        return (f"Dataset({len(self)} experiences, state dim {self.x.shape[1]}, action dim "
                f"{self.u.shape[1]}, {int(self.terminal.sum())} terminal, "
                f"{len(np.unique(self.episode))} episodes)")

    def __getstate__(self) -> Dict[str, Any]:
        """The arrays and the meta data (as JSON), for :mod:`cvq.persist` and pickle."""
        return {"x": self.x, "u": self.u, "r": self.r, "x_next": self.x_next,
                "terminal": self.terminal, "episode": self.episode, "meta": persist.to_json(self.meta)}

    @classmethod
    def from_state(cls, state: Dict[str, Any]) -> "Dataset":
        """Rebuild a data set from :meth:`__getstate__`'s dict (ValueError if it is damaged)."""
        need = ["x", "u", "r", "x_next", "terminal", "episode"]
        missing = [k for k in need if k not in state]
        if missing:
            raise ValueError(f"it is missing {missing}")
        return cls(meta=persist.state_json(state, "meta"), **{k: state[k] for k in need})

    def __reduce__(self):
        return (type(self).from_state, (self.__getstate__(),))

    def save(self, path: Union[str, Path]) -> Path:
        """Write to ``path`` (a ``.npz`` file; the suffix is added if missing). Returns the path."""
        return persist.save(self, path)

    @classmethod
    def load(cls, path: Union[str, Path]) -> "Dataset":
        """Read a file written by :meth:`save`. Raises ValueError for foreign or damaged files."""
        return persist.load(path, expect=cls)


persist.register("cvq.dataset", Dataset, "cvq data set")


def box_bounds(space: Any, what: str, low: Any = None, high: Any = None) -> Tuple[np.ndarray, np.ndarray]:
    """The bounds of a flat gymnasium Box (or explicit ``low``/``high``) as float64 vectors.

    ``space`` may be None when both bounds are given; any other space must be a 1-D ``Box``
    (bounds given beside it override its own), else ValueError naming ``what``."""
    from gymnasium import spaces

    if space is not None and not isinstance(space, spaces.Box):
        raise ValueError(f"{what}: cvq takes only 1-D gymnasium Box spaces (continuous values) for "
                         f"observations and actions, got {type(space).__name__}: {space!r}")
    if space is not None and len(space.shape) != 1:
        hint = " (gymnasium.wrappers.FlattenObservation flattens one)" if what == "observation" else ""
        raise ValueError(f"{what}: cvq takes only 1-D gymnasium Box spaces, got shape {space.shape}{hint}")
    lo = np.asarray(space.low if low is None else low, dtype=np.float64).reshape(-1)
    hi = np.asarray(space.high if high is None else high, dtype=np.float64).reshape(-1)
    if space is not None:
        n = int(np.prod(space.shape))
        lo, hi = np.broadcast_to(lo, (n,)), np.broadcast_to(hi, (n,))
    return lo, hi


class _FlagCounts:
    """How often boolean ``info`` entries were true: frames, episodes where they ever were, and
    episodes that terminated on a frame where they were (e.g. BallChase's ``goal_reached``)."""

    def __init__(self, keys: Sequence[str]):
        self.keys = tuple(keys)
        self.frames = dict.fromkeys(self.keys, 0)
        self.episodes = dict.fromkeys(self.keys, 0)
        self.terminal = dict.fromkeys(self.keys, 0)
        self._seen: set = set()

    def frame(self, info: Dict[str, Any]) -> None:
        for k in self.keys:
            if info.get(k):
                self.frames[k] += 1
                self._seen.add(k)

    def episode_end(self, info: Dict[str, Any], terminated: bool) -> None:
        for k in self._seen:
            self.episodes[k] += 1
        self._seen = set()
        for k in self.keys:
            if terminated and info.get(k):
                self.terminal[k] += 1

    def meta(self) -> Dict[str, Any]:
        """The counts; an episode still open counts as one in which a flag was true."""
        return {k: {"frames": self.frames[k], "episodes": self.episodes[k] + (k in self._seen),
                    "terminated_episodes": self.terminal[k]} for k in self.keys}


def collect(env, frames: int, *, seed: int = 0, state_grid=None, timing: Union[bool, TimingSpec] = True,
            timeout: Optional[int] = None, hysteresis: Optional[float] = None, same_vertex: Optional[bool] = None,
            reset_options: Optional[dict] = None, progress: bool = False,
            desc: str = "collect", explore: Optional[str] = None, action_grid=None,
            info_flags: Sequence[str] = (), collection: Optional[CollectionSpec] = None) -> Dataset:
    """Drive ``env`` for ``frames`` frames with random actions, each held until the next update
    time (paper, section 3.3: ``cvq.UpdateTiming`` on ``state_grid``), and return the experiences.

    ``collection``: how to explore (a :class:`cvq.CollectionSpec`). None: the env's recommended
    collection, ``env.unwrapped.collection()``, when it offers one (``cvq/BallChase-v0`` does:
    representative actions, episodes through the goal, goal starts; see
    :class:`cvq.envs.collection.BallChaseCollection`), else the plain ``CollectionSpec()``:
    uniform actions from the env as it is. ``explore``, when given, overrides the spec's.

    ``timing``: a :class:`cvq.TimingSpec`, or ``True``/``False`` with the loose ``timeout``,
    ``hysteresis`` and ``same_vertex`` (None: the spec's defaults, 30, 0.01 and False).
    ``timing=False`` records every frame as an experience (a new random action each frame).

    Episodes restart whenever the environment terminates or truncates (time limit); an env
    that does not terminate at its goal (BallChase-v0 with ``terminate_on_goal=False``) is
    simply driven on through it. The first reset uses ``seed``, later resets continue the env's
    own seeded generator, and the actions come from one generator ``np_random(seed)``: the same
    seed gives the same data set. Experiences of the interval still open when the frame budget
    runs out are dropped. ``progress=True`` shows a progress bar (off by default, as for every
    long call of the library).

    ``explore`` says how the random action of an interval is drawn: ``"uniform"`` (the plain
    spec's) uniformly over the continuous box ``env.action_space``; ``"representative"`` uniformly among
    the vertices of ``action_grid`` (the representative actions, e.g. the agent's 5 x 5 grid;
    standard Q-learning's random selection over its action set A), so each vertex, the exact
    zero torque included, is chosen with probability 1/|A|. Either way the draw uses the same
    seeded generator and the action is held until the next update time. A ``Discrete(n, start)``
    action space gets uniformly random integer actions (``explore="representative"`` is the
    same draw there: the set's actions are its representative actions; an ``action_grid``, if
    given, must be ``cvq.Grid.discrete(n)``), kept in the data set as the env's actions,
    shape ``(K, 1)``. ``"mixture"`` draws a uniform or a representative action with probability
    1/2 each, per interval.

    ``meta`` records the seed, the timing, the episodes started, terminated and truncated, why
    each interval ended, and, for each key of ``info_flags`` (boolean entries of the env's
    ``info``), the frames on which it was true, the episodes in which it ever was, and the
    episodes that terminated with it (``cvq.paper.experiment.TASK_FLAGS`` are BallChase's).

    On several cores: :func:`cvq.streams.collect_streams` splits ``frames`` into seeded streams,
    one process each, merged in a fixed order (its one stream is this function's data set).
    """
    if frames < 1:
        raise ValueError(f"frames must be >= 1, got {frames}")
    if collection is None:
        collection = recommended(env)
    elif not isinstance(collection, CollectionSpec):
        raise TypeError(f"collect: collection must be a cvq.CollectionSpec or None, got {type(collection).__name__}")
    explore = collection.explore if explore is None else explore
    choose = _random_actions(env, explore, action_grid, np_random(seed))
    spec = TimingSpec.of(timing, timeout, hysteresis, same_vertex)
    if spec.enabled and state_grid is None:
        raise ValueError("collect: timing=True needs the state_grid the update timing works on")
    with collection.exploring(env, seed) as explored:
        record = _drive(explored, frames, seed, state_grid, spec, choose, reset_options, info_flags, progress, desc)
    meta = {"seed": None if seed is None else int(seed), "frames": int(frames), **record.counts(),
            "timing": spec.enabled, "timeout": spec.timeout, "hysteresis": spec.hysteresis,
            "same_vertex": spec.same_vertex, "fire_reasons": record.reasons, "explore": explore,
            "collection": collection.meta(), "info_flags": record.flags.meta(),
            "env_id": getattr(getattr(env, "spec", None), "id", None)}
    n = int(np.prod(np.shape(env.observation_space.low))) if hasattr(env.observation_space, "low") else 0
    m = 1 if is_discrete_space(env.action_space) else int(env.action_space.shape[0])
    return record.dataset(n, m, meta)


def _drive(env: Any, frames: int, seed: Optional[int], state_grid: Any, spec: TimingSpec, choose: Any,
           reset_options: Optional[dict], info_flags: Sequence[str], progress: bool, desc: str) -> "_Recording":
    """:func:`collect`'s loop: ``frames`` frames of ``env``, recorded.

    The steps of :func:`cvq.rollout.rollout` on a :class:`cvq.rollout.SingleEnvLoop` with one
    segmenter (the same actions, draws and experiences: tests/test_data_loop.py runs both),
    written out for one env: collection is the pipeline's longest stage, and the generic loop's
    batching costs a third of a physics step per frame."""
    seg = spec.segmenter(state_grid)
    to_env = _discrete_env_action if is_discrete_space(env.action_space) else _float32_action
    record = _Recording(info_flags)
    bar = progress_bar(progress, frames, desc, "frame")
    obs = _row(env.reset(seed=seed, options=reset_options)[0])
    try:
        for t in range(frames):
            action = seg.held
            if action is None:
                action = np.asarray(choose(obs[None]), dtype=np.float64)[0]
            out, r, term, trunc, info = env.step(to_env(action[None])[0])
            final = _row(out)
            term, trunc = bool(term), bool(trunc)
            exp = seg.step(obs, action, float(r), final, term, trunc)
            if term or trunc:
                seg.reset()
                obs = _row(env.reset(options=reset_options)[0])
            else:
                obs = final
            record.frame(info, term, trunc, exp, seg.last_reason)
            if bar is not None and ((t + 1) % 256 == 0 or t == frames - 1):
                bar.update(t + 1 - bar.n)  # rate-limited by tqdm's mininterval
    finally:
        if bar is not None:
            bar.close()
    return record


def _row(obs: Any) -> np.ndarray:
    """An observation as the float64 vector the segmenter and the data set keep."""
    return np.asarray(obs, dtype=np.float64).reshape(-1)


def _float32_action(actions: np.ndarray) -> np.ndarray:
    """A Box env's actions as float32 (the dtype of ``cvq/BallChase-v0``'s action space)."""
    return actions.astype(np.float32)


def _discrete_env_action(actions: np.ndarray) -> np.ndarray:
    """A ``(B, 1)`` column of a Discrete space's actions as the env takes them, int64 ``(B,)``."""
    return np.rint(actions[:, 0]).astype(np.int64)


def _random_discrete_actions(space: Any, action_grid: Any, rng: np.random.Generator):
    """``rows -> (B, 1)`` uniformly random actions of a ``Discrete(n, start)`` space on ``rng``."""
    grid, start = discrete_space_action_set(space)
    if action_grid is not None and action_grid != grid:
        raise ValueError(f"collect: action_grid {action_grid!r} is not the action set of env.action_space "
                         f"{space!r} ({grid!r})")
    actions = ActionSet(grid)
    return lambda rows: actions.random(rng, len(rows)) + start


def _random_actions(env: Any, explore: str, action_grid: Any, rng: np.random.Generator):
    """The exploration of :func:`collect`: ``rows -> (B, m)`` random actions on ``rng``."""
    if explore not in EXPLORE_MODES:
        raise ValueError(f"collect: explore must be one of {EXPLORE_MODES}, got {explore!r}")
    if is_discrete_space(env.action_space):
        return _random_discrete_actions(env.action_space, action_grid, rng)
    low, high = box_bounds(env.action_space, "env.action_space")
    if explore == "uniform":
        return lambda rows: rng.uniform(low, high, (len(rows), len(low)))
    if action_grid is None:
        raise ValueError(f'collect: explore="{explore}" needs the action_grid whose vertices to draw from '
                         f'(e.g. action_grid=agent.action_grid)')
    reps = np.asarray(action_grid.vertices, dtype=np.float64).reshape(-1, len(low))
    if explore == "mixture":
        return lambda rows: np.array([_mixture_action(rng, low, high, reps) for _ in range(len(rows))])
    return lambda rows: _representative(rng, reps, len(rows))


def _representative(rng: np.random.Generator, reps: np.ndarray, rows: int) -> np.ndarray:
    """``rows`` representative actions drawn uniformly, ``(rows, m)``; one row (collection's
    every interval) draws the scalar, the same number as ``size=1`` without its array."""
    if rows == 1:
        return reps[rng.integers(len(reps))][None]
    return reps[rng.integers(len(reps), size=rows)]


def _mixture_action(rng: np.random.Generator, low: np.ndarray, high: np.ndarray, reps: np.ndarray) -> np.ndarray:
    """``explore="mixture"``: the uniform box half of the time, a held representative action the
    other half. The box explores the torques between the representative ones; the representative
    half holds exact ones, (0, 0) among them, which uniform torques almost never do (a robot that
    holds still at the goal is what the goal's row of Q must see)."""
    if rng.random() < 0.5:
        return rng.uniform(low, high)
    return reps[rng.integers(len(reps))]


class _Recording:
    """What :func:`collect` keeps of its steps: the experiences, their episodes, why each
    interval ended, and the episode and ``info`` flag counts."""

    def __init__(self, info_flags: Sequence[str]) -> None:
        self.rows: list = []
        self.reasons: Dict[str, int] = {}
        self.flags = _FlagCounts(info_flags)
        self.episode = self.terminated = self.truncated = 0

    def frame(self, info: Dict[str, Any], term: bool, trunc: bool, exp: Optional[Experience],
              reason: Optional[str]) -> None:
        """One frame: its ``info``, whether it ended the episode, and the experience it closed."""
        self.flags.frame(info)
        if exp is not None:
            self.rows.append((*exp, self.episode))
            self.reasons[reason or "?"] = self.reasons.get(reason or "?", 0) + 1
        if term or trunc:
            self.terminated += term
            self.truncated += trunc and not term
            self.flags.episode_end(info, term)
            self.episode += 1

    def counts(self) -> Dict[str, int]:
        return {"episodes_started": self.episode + 1, "episodes_terminated": self.terminated,
                "episodes_truncated": self.truncated}

    def dataset(self, n: int, m: int, meta: Dict[str, Any]) -> Dataset:
        if not self.rows:
            return Dataset(np.zeros((0, n)), np.zeros((0, m)), np.zeros(0), np.zeros((0, n)),
                           np.zeros(0, bool), np.zeros(0, np.int64), meta)
        x, u, r, xn, term, episode = (np.array(c) for c in zip(*self.rows))
        return Dataset(x, u, r, xn, term, episode.astype(np.int64), meta)
