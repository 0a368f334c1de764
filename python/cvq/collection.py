"""How :func:`cvq.data.collect` explores an env: :class:`CollectionSpec`, an env's recommended collection.

Random actions from the env's own starts are not always enough data for offline replay: an env
whose goal random actions pass through but never rest in leaves the goal's row of Q unlearned.
An env that knows what its exploration needs offers ``collection()`` (on ``env.unwrapped``),
returning a :class:`CollectionSpec`; :func:`cvq.data.collect` uses it unless given another
(``collection=cvq.CollectionSpec()`` is the plain collection: uniform actions from the env as it
is). ``cvq/BallChase-v0`` offers :class:`cvq.envs.collection.BallChaseCollection`.
"""
from __future__ import annotations

import contextlib
import dataclasses
from dataclasses import dataclass
from typing import Any, Dict, Iterator, Literal, Optional, Tuple

__all__ = ["CollectionSpec", "EXPLORE_MODES", "recommended"]

Explore = Literal["uniform", "representative", "mixture"]
#: how :func:`cvq.data.collect` draws each interval's random action
EXPLORE_MODES: Tuple[str, ...] = ("uniform", "representative", "mixture")


@dataclass(frozen=True)
class CollectionSpec:
    """The plain collection: ``explore`` actions (held until each update time) from the env as it is.

    Parameters
    ----------
    explore
        How each interval's random action is drawn: ``"uniform"`` over the action box,
        ``"representative"`` among the vertices of the agent's action grid (the exact zero
        torque among them), ``"mixture"`` one or the other per interval (see :func:`cvq.data.collect`).

    Subclasses (an env's own recommendation) add fields and override :meth:`exploring`.
    """

    explore: Explore = "uniform"

    def __post_init__(self) -> None:
        if self.explore not in EXPLORE_MODES:
            raise ValueError(f"collection: explore must be one of {EXPLORE_MODES}, got {self.explore!r}")

    @contextlib.contextmanager
    def exploring(self, env: Any, seed: Optional[int]) -> Iterator[Any]:
        """The env that collection steps, while it runs (``env`` as it is; a subclass may
        wrap or reconfigure it, and must leave it as it was afterwards)."""
        yield env

    def meta(self) -> Dict[str, Any]:
        """The spec as a JSON-able dict, for a data set's ``meta``."""
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        return {"spec": type(self).__name__,
                **{k: list(v) if isinstance(v, tuple) else v for k, v in fields.items()}}


def recommended(env: Any) -> CollectionSpec:
    """``env.unwrapped.collection()`` when the env offers one, else the plain :class:`CollectionSpec`."""
    offer = getattr(getattr(env, "unwrapped", env), "collection", None)
    if offer is None:
        return CollectionSpec()
    spec = offer()
    if not isinstance(spec, CollectionSpec):
        raise TypeError(f"collect: env.unwrapped.collection() must return a cvq.CollectionSpec, "
                        f"got {type(spec).__name__}")
    return spec
