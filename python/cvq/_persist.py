"""The file format of a saved learner, and ``cvq.load``.

A learner is written as a numpy ``.npz`` archive (exactly at the path given; no suffix is
added) holding these arrays:

=================  ==========================================================
key                contents
=================  ==========================================================
``format``         the string ``"cvq.learner"``
``version``        format version, currently 1
``kind``           ``"ContinuousQ"`` or ``"TabularQ"``
``alpha``          learning rate
``gamma``          discount factor
``q``              the (N, M) table Q_ij, float64
``rng_state``      the exploration generator's four uint64 words
``state_uniform``  whether the state grid is evenly spaced
``state_axis_K``   breakpoints of state axis K, for K = 0 .. n-1
``action_*``       the same for the action grid
=================  ==========================================================

Nothing is pickled, so loading a file runs no code from it.
"""
from __future__ import annotations

import os
import zipfile
from typing import Any, Union

import numpy as np

FORMAT = "cvq.learner"
VERSION = 1

PathLike = Union[str, "os.PathLike[str]"]


def _grid_arrays(prefix: str, grid: Any) -> dict[str, np.ndarray]:
    out = {f"{prefix}_uniform": np.array(grid.uniform)}
    for k, pts in enumerate(grid.points):
        out[f"{prefix}_axis_{k}"] = np.asarray(pts, dtype=np.float64)
    return out


def _grid_from(prefix: str, data: Any) -> Any:
    from cvq._core import Grid

    axes = []
    while f"{prefix}_axis_{len(axes)}" in data:
        axes.append(np.asarray(data[f"{prefix}_axis_{len(axes)}"], dtype=np.float64))
    if not axes:
        raise ValueError(f"path: the file has no {prefix} grid")
    if bool(data[f"{prefix}_uniform"]):
        grid = Grid([a[0] for a in axes], [a[-1] for a in axes], [len(a) for a in axes])
        if all(np.array_equal(a, b) for a, b in zip(grid.points, axes)):
            return grid
    return Grid.from_points(axes)


def save_learner(learner: Any, path: PathLike) -> None:
    """Write ``learner`` to ``path`` in the format described in this module."""
    arrays: dict[str, np.ndarray] = {
        "format": np.array(FORMAT),
        "version": np.array(VERSION),
        "kind": np.array(type(learner).__name__),
        "alpha": np.array(learner.alpha),
        "gamma": np.array(learner.gamma),
        "q": learner.q,
        "rng_state": np.array(learner.rng_state, dtype=np.uint64),
    }
    arrays.update(_grid_arrays("state", learner.state_grid))
    arrays.update(_grid_arrays("action", learner.action_grid))
    with open(os.fspath(path), "wb") as f:
        np.savez(f, **arrays)


def load_learner(path: PathLike, cls: Any = None) -> Any:
    """Read a learner written by ``save``; ``cls`` (if given) must be the class it holds."""
    from cvq import _core

    where = os.fspath(path)
    try:
        with np.load(where, allow_pickle=False) as data:
            if "format" not in data.files or str(data["format"]) != FORMAT:
                raise ValueError(f"path: {where!r} is not a cvq learner file")
            version = int(data["version"])
            if version != VERSION:
                raise ValueError(f"path: {where!r} has format version {version}; this cvq reads {VERSION}")
            kind = str(data["kind"])
            if kind not in ("ContinuousQ", "TabularQ"):
                raise ValueError(f"path: {where!r} holds an unknown learner kind {kind!r}")
            if cls is not None and cls.__name__ not in (kind, "QLearner"):
                raise ValueError(f"path: {where!r} holds a {kind}, not a {cls.__name__}")
            learner = getattr(_core, kind)(
                _grid_from("state", data),
                _grid_from("action", data),
                alpha=float(data["alpha"]),
                gamma=float(data["gamma"]),
                seed=0,
            )
            learner.q = data["q"]
            learner.rng_state = [int(v) for v in data["rng_state"]]
            return learner
    except (zipfile.BadZipFile, EOFError, KeyError) as e:
        raise ValueError(f"path: {where!r} is not a readable cvq learner file ({e})") from None
    except OSError as e:
        if os.path.exists(where):
            raise ValueError(f"path: {where!r} is not a readable cvq learner file ({e})") from None
        raise


def load(path: PathLike) -> Any:
    """Read a ``ContinuousQ`` or ``TabularQ`` saved with ``save``, whichever the file holds."""
    return load_learner(path)
