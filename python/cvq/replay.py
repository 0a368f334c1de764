"""Offline replay of a fixed data set until the greedy policy is stable: the one sweep loop that
:meth:`cvq.Agent.fit`, :func:`cvq.refinement.refine` and the experiment share."""
from __future__ import annotations

import functools
from typing import Any, Dict, Optional, Tuple

import numpy as np

__all__ = ["arrays", "fit_until_stable", "anneal"]


def arrays(data: Any, where: str = "data") -> Tuple[np.ndarray, ...]:
    """``(X, U, R, X_next, terminal)`` of a :class:`cvq.data.Dataset` or of such a tuple."""
    get = getattr(data, "arrays", None)
    if callable(get):
        return tuple(get())
    try:
        X, U, R, XN, T = data
    except (TypeError, ValueError):
        raise ValueError(f"{where}: expected a cvq.data.Dataset or a tuple "
                         f"(X, U, R, X_next, terminal)") from None
    return X, U, R, XN, T


def fit_until_stable(learner: Any, data: Any, *, max_sweeps: int = 300, patience: int = 5,
                     min_sweeps: int = 1, shuffle: Optional[int] = None, until_stable: bool = True,
                     progress: bool = False, desc: str = "fit") -> Dict[str, Any]:
    """Replay ``data`` into ``learner`` (a bare :class:`cvq.ContinuousQ` or :class:`cvq.TabularQ`)
    sweep by sweep until its greedy policy stops changing.

    One call of the core's :meth:`cvq.QLearner.fit_until_stable` (the data checked once, the
    contribution values computed once): sweep ``k`` runs as ``learner.fit(..., epochs=1)`` would,
    in the recorded order, or with ``shuffle`` in a permutation seeded by ``shuffle + k``. After
    each sweep the snapshot
    ``greedy_indices()`` (the best representative action of every representative state) is
    compared with the previous one; replay stops once it has not changed for ``patience``
    sweeps (and at least ``min_sweeps`` ran), or after ``max_sweeps``; with ``until_stable``
    False it always runs ``max_sweeps``. Returns ``sweeps``, ``converged``, ``td`` (mean |TD
    error| per sweep), ``changed`` (states whose best action changed, per sweep), ``patience``.

    Raises:
        ValueError: an empty data set, or ``max_sweeps``/``patience`` below 1.
    """
    X, U, R, XN, T = arrays(data, "fit: data")
    if len(X) == 0:
        raise ValueError("fit: the data set is empty")
    if max_sweeps < 1 or patience < 1:
        raise ValueError(f"fit: max_sweeps and patience must be >= 1, got {max_sweeps} and {patience}")
    bar = None
    if progress:
        from tqdm.auto import tqdm  # type: ignore[import-untyped]
        bar = tqdm(total=max_sweeps, desc=desc, unit="sweep", leave=False)
    callback = None if bar is None else functools.partial(_advance, bar)
    try:
        history: Dict[str, Any] = learner.fit_until_stable(
            X, U, R, XN, T, max_sweeps=max_sweeps, patience=patience, min_sweeps=min_sweeps,
            shuffle=None if shuffle is None else int(shuffle), until_stable=until_stable,
            callback=callback)
    finally:
        if bar is not None:
            bar.close()
    return history


def anneal(learner: Any, data: Any, *, halvings: int = 3, every: int = 10, tail: int = 20,
           shuffle: Optional[int] = None, progress: bool = False, desc: str = "anneal") -> Dict[str, Any]:
    """Continue the replay of ``data`` into ``learner`` with a decreasing step size: sweep k
    (from 0) runs at ``alpha / 2**min(k // every, halvings)``, for ``every * halvings + tail``
    sweeps (``every`` at alpha, ``every`` at alpha / 2, ..., then ``tail`` at
    alpha / 2**halvings); the learner's own alpha is restored at the end.

    Why: eq. (9) with a constant alpha makes every entry of the table an exponentially weighted
    average of its last ~2 / alpha targets (about 9 at the paper's 0.2), in the order replayed,
    not of all its experiences. Where two actions' values differ by less than that noise (far
    from the goal one update interval moves the ball a few pixels, whatever the action) the
    greedy action of eq. (6) is the noise's. Halving alpha lets each entry settle on the mean of
    its targets (the step sizes of Robbins and Monro: their sum grows without bound, their
    squares' does not, in the limit of many halvings). Run it after :func:`fit_until_stable`.
    The defaults are those tuned for the ball chase (docs/research/annealing.md).

    Sweeps are those of :func:`fit_until_stable` with ``until_stable`` False, in the recorded
    order, or with ``shuffle`` in permutations seeded by ``shuffle + k`` for the k-th sweep of
    the annealing. Returns ``sweeps``, ``alpha`` (per sweep), ``td`` (mean |TD error| per
    sweep) and ``changed`` (states whose best action changed, per sweep).

    Raises:
        ValueError: ``halvings`` below 0, ``every`` or ``tail`` below 1, or bad ``data`` (as
        :func:`fit_until_stable`); the learner is unchanged then.
    """
    for name, value, least in (("halvings", halvings, 0), ("every", every, 1), ("tail", tail, 1)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
            raise ValueError(f"anneal: {name} must be an integer >= {least}, got {value!r}")
    alpha0 = learner.alpha
    history: Dict[str, Any] = {"sweeps": 0, "alpha": [], "td": [], "changed": []}
    try:
        for stage in range(halvings + 1):
            learner.alpha = alpha0 / 2.0 ** (stage if stage < halvings else halvings)
            n = every if stage < halvings else tail
            h = fit_until_stable(learner, data, max_sweeps=n, until_stable=False, progress=progress,
                                 shuffle=None if shuffle is None else int(shuffle) + history["sweeps"],
                                 desc=f"{desc} alpha={learner.alpha:.3g}")
            history["sweeps"] += h["sweeps"]
            history["alpha"] += [learner.alpha] * h["sweeps"]
            history["td"] += list(h["td"])
            history["changed"] += list(h["changed"])
    finally:
        learner.alpha = alpha0
    return history


def _advance(bar: Any, sweep: int, td: float, changed: int) -> None:
    bar.update(1)
    bar.set_postfix(changed=changed, td=f"{td:.4f}")
