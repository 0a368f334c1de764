"""Online learning done as a tabular-family learner should: memory, optimism, and the options
:class:`cvq.Agent` takes for them.

* **Memory** (``memory_size``, ``replays``): the agent keeps its last ``memory_size``
  experiences in a :class:`cvq.Memory` and, at every update, learns the new experience (eq. 9),
  stores it, then learns ``replays`` stored experiences drawn uniformly (Dyna-style replay).
  The replay runs in the core; its cost is ``replays`` updates per update, so the budget is
  set per update, and the number of updates per frame is that of the time to update.
* **Optimism** (``initial_q``): every entry of the table starts at ``initial_q``, and
  :func:`optimistic_q` computes a bound from the reward's bound and gamma, so that actions not
  yet tried look better than tried ones until experience says otherwise.
"""
from __future__ import annotations

import math
from typing import Any, Dict, Optional

import numpy as np

from cvq import _core
from cvq.errors import argument_error, count

__all__ = ["optimistic_q", "OnlineOptions"]


def optimistic_q(reward_max: float, gamma: float, frames_per_update: int = 1) -> float:
    """An upper bound on Q from a bound on the reward of one frame.

    An experience sums the rewards of at most ``frames_per_update`` frames (the time to
    update's ``timeout``; 1 with ``timing=False``) and ``gamma`` discounts once per experience,
    so with ``reward_max >= 0`` no return exceeds ``reward_max * frames_per_update / (1 -
    gamma)``; with ``reward_max < 0`` none exceeds ``reward_max`` (one frame, then the end).
    Either way the bound is ``max(reward_max, reward_max * frames_per_update / (1 - gamma))``.

    Raises:
        ArgumentError: a ``reward_max`` that is not finite, ``gamma`` outside [0, 1), or
            ``frames_per_update`` below 1.
    """
    if not math.isfinite(float(reward_max)):
        raise argument_error("reward_max", f"must be finite, got {reward_max!r}")
    if not 0.0 <= float(gamma) < 1.0:
        raise argument_error("gamma", f"must lie in [0, 1), got {gamma!r}")
    if isinstance(frames_per_update, bool) or not isinstance(frames_per_update, (int, np.integer)) \
            or frames_per_update < 1:
        raise argument_error("frames_per_update", f"must be an int >= 1, got {frames_per_update!r}")
    r = float(reward_max)
    return max(r, r * int(frames_per_update) / (1.0 - float(gamma)))


def reward_bound(env: Any) -> Optional[float]:
    """The upper reward bound an env declares (``reward_range``, kept by older gymnasium and
    some wrappers), or None when it declares none or an infinite one."""
    rng = getattr(getattr(env, "unwrapped", env), "reward_range", None)
    if rng is None:
        return None
    high = float(rng[1])
    return high if math.isfinite(high) else None


class OnlineOptions:
    """The memory an agent learns online with (None without one) and its replays per update.

    ``memory_size`` 0 keeps no memory (every experience is learned once, the paper's loop);
    ``replays`` needs a memory. The memory's draws are seeded from ``seed``.
    """

    def __init__(self, learner: Any, memory_size: int, replays: int, seed: int) -> None:
        self.memory_size = count(memory_size, "memory_size", minimum=0)
        self.replays = count(replays, "replays", minimum=0)
        if self.replays and not self.memory_size:
            raise argument_error("replays", f"needs a memory (memory_size >= 1), got replays={replays} "
                                            "with memory_size=0")
        self.memory = _core.Memory(learner, self.memory_size, seed) if self.memory_size else None

    def learn(self, learner: Any, exp: Any) -> float:
        """Learns one experience (eq. 9 / 1), with the memory's replay when there is one."""
        if self.memory is None:
            return float(learner.update(*exp))
        return float(self.memory.learn(learner, *exp, replays=self.replays))

    def settings(self) -> Dict[str, Any]:
        return {"memory_size": self.memory_size, "replays": self.replays}

    def state(self) -> Dict[str, Any]:
        """The memory's arrays and generator under ``memory/`` (nothing without a memory)."""
        if self.memory is None:
            return {}
        return {f"memory/{k}": v for k, v in self.memory.__getstate__().items()}

    @classmethod
    def from_state(cls, learner: Any, settings: Dict[str, Any], state: Dict[str, Any]) -> "OnlineOptions":
        """Options of a saved agent: its memory as saved (files without one: no memory)."""
        self = cls(learner, int(settings.get("memory_size", 0)), int(settings.get("replays", 0)), 0)
        if self.memory is not None:
            saved = {k[len("memory/"):]: v for k, v in state.items() if k.startswith("memory/")}
            self.memory = _core.Memory.from_state({k: _plain(v) for k, v in saved.items()})
        return self


def _plain(v: Any) -> Any:
    """A 0-d array from a file as its Python number (the core reads counts as ints)."""
    a = np.asarray(v)
    return a.item() if a.ndim == 0 else a
