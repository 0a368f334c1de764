"""The time to update (paper, section 3.3): its settings, and cutting a frame stream at it.

:class:`TimingSpec` is the one description of *when* to update that :class:`cvq.Agent`,
:func:`cvq.data.collect` and :meth:`cvq.Agent.learn` take; it builds the core's
:class:`cvq.UpdateTiming` on a state grid. :class:`Segmenter` turns the per-frame loop of a
gymnasium environment into experiences, one per interval between two update times::

    (x at the last update, the action held since then, the reward accumulated, x now, terminal)
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional, Tuple

import numpy as np

from cvq import _core

__all__ = ["TimingSpec", "Segmenter", "Experience"]

Experience = Tuple[np.ndarray, np.ndarray, float, np.ndarray, bool]

# The core checks a timing's numbers when it builds one; any grid serves for that check.
_CHECK_GRID = _core.Grid([0.0], [1.0], [2])


@dataclass(frozen=True)
class TimingSpec:
    """When to update: at the paper's update times (``enabled``), or on every frame.

    Parameters
    ----------
    enabled
        ``True``: update at the update times of section 3.3 (a peak of the dominant
        contribution value, a timeout, or the episode's end), holding the action in between;
        ``False``: every frame is an experience.
    timeout
        Frames without an update before one is forced (>= 1).
    hysteresis
        How far the dominant contribution must fall below its maximum to count as a peak (>= 0).
    same_vertex
        Whether a peak at the vertex of the last update counts.

    The core checks the numbers once, when the spec is made (ValueError naming the field,
    whether or not ``enabled``), and gives back the values it will use.

    Example::

        spec = cvq.TimingSpec(timeout=20)
        agent = cvq.Agent(env, timing=spec)
        data = cvq.data.collect(env, 10_000, state_grid=agent.state_grid, timing=spec)
    """

    enabled: bool = True
    timeout: int = 30
    hysteresis: float = 0.01
    same_vertex: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, (bool, np.bool_)):
            raise TypeError(f"timing: enabled must be a bool, got {type(self.enabled).__name__} {self.enabled!r}")
        checked = _core.UpdateTiming(_CHECK_GRID, timeout=self.timeout, hysteresis=self.hysteresis,
                                     same_vertex=self.same_vertex)
        object.__setattr__(self, "enabled", bool(self.enabled))
        object.__setattr__(self, "timeout", int(checked.timeout))
        object.__setattr__(self, "hysteresis", float(checked.hysteresis))
        object.__setattr__(self, "same_vertex", bool(checked.same_vertex))

    @classmethod
    def of(cls, timing: Any = True, timeout: Optional[int] = None, hysteresis: Optional[float] = None,
           same_vertex: Optional[bool] = None) -> "TimingSpec":
        """A spec from the shorthand ``timing=True/False`` and the loose keywords (None: the
        default), or ``timing`` itself when it is a spec (then the loose keywords must be None)."""
        loose = {k: v for k, v in (("timeout", timeout), ("hysteresis", hysteresis),
                                   ("same_vertex", same_vertex)) if v is not None}
        if isinstance(timing, TimingSpec):
            if loose:
                raise TypeError(f"timing: {sorted(loose)} given beside a TimingSpec; put them in the spec")
            return timing
        return cls(enabled=timing, **loose)

    def update_timing(self, state_grid: _core.Grid) -> Optional[_core.UpdateTiming]:
        """A fresh :class:`cvq.UpdateTiming` on ``state_grid``, or None when not ``enabled``."""
        if not self.enabled:
            return None
        return _core.UpdateTiming(state_grid, timeout=self.timeout, hysteresis=self.hysteresis,
                                  same_vertex=self.same_vertex)

    def segmenter(self, state_grid: Optional[_core.Grid]) -> "Segmenter":
        """A :class:`Segmenter` with a fresh timing of this spec on ``state_grid`` (which may be
        None when not ``enabled``)."""
        if self.enabled and state_grid is None:
            raise ValueError("timing: the time to update needs the state_grid it works on")
        return Segmenter(self.update_timing(state_grid) if state_grid is not None else None)


class Segmenter:
    """Cut a stream of frames into experiences at the update times of :class:`cvq.UpdateTiming`.

    Feed it every frame with :meth:`step`. With ``timing=None`` every frame is one experience
    (the standard "update every step"). The first frame of an interval fixes the interval's start
    state and its action; the action passed on later frames of the interval is ignored, since
    the caller is expected to hold it (see :attr:`holding`).

    Episode end: a ``terminated`` frame closes the interval as terminal (no bootstrap); a
    ``truncated`` frame (time limit) closes it as non-terminal, so the learner still bootstraps
    from the last state. Either way the next frame opens a new interval and re-anchors the timing.
    """

    def __init__(self, timing: Optional[Any] = None):
        self.timing = timing
        self._x0: Optional[np.ndarray] = None
        self._u: Optional[np.ndarray] = None
        self._r = 0.0
        self._new_episode = True
        self.last_reason: Optional[str] = None

    @property
    def holding(self) -> bool:
        """True while an interval is open, i.e. the action of :attr:`held_action` must be held."""
        return self._x0 is not None

    @property
    def held_action(self) -> Optional[np.ndarray]:
        return None if self._u is None else self._u.copy()

    @property
    def held(self) -> Optional[np.ndarray]:
        """:attr:`held_action` without the copy, for a loop that only reads it."""
        return self._u

    def reset(self) -> None:
        """Forget any open interval (start of a new episode: the timing re-anchors on the next frame)."""
        self._x0 = None
        self._u = None
        self._r = 0.0
        self._new_episode = True

    def step(self, obs, action, reward, next_obs, terminated: bool, truncated: bool) -> Optional[Experience]:
        """Record one frame; return an experience when an update time is reached, else None."""
        next_obs = np.asarray(next_obs, dtype=np.float64).reshape(-1)
        if self._x0 is None:
            self._x0 = np.asarray(obs, dtype=np.float64).reshape(-1).copy()
            self._u = np.asarray(action, dtype=np.float64).reshape(-1).copy()
            self._r = 0.0
            if self.timing is not None and self._new_episode:
                self.timing.reset(self._x0)
            self._new_episode = False
        self._r += float(reward)  # summed over the interval; the learner discounts once (eq. 9)
        end = bool(terminated) or bool(truncated)
        if self.timing is None:
            fire = True
            self.last_reason = "terminal" if end else "step"
        else:
            fire = bool(self.timing.step(next_obs, terminal=end))
            self.last_reason = self.timing.reason
        if not fire:
            return None
        assert self._x0 is not None and self._u is not None
        exp: Experience = (self._x0, self._u, self._r, next_obs.copy(), bool(terminated))
        if end:
            self.reset()
        else:
            # The timing re-anchors itself at next_obs; the next interval starts there.
            self._x0 = None
            self._u = None
            self._r = 0.0
        return exp
