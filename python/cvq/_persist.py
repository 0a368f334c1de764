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

import contextlib
import os
import zipfile
from typing import Any, Iterator, Union

import numpy as np

FORMAT = "cvq.learner"
VERSION = 1

PathLike = Union[str, "os.PathLike[str]"]


def _grid_arrays(prefix: str, grid: Any) -> dict[str, np.ndarray]:
    out = {f"{prefix}_uniform": np.array(grid.is_uniform)}
    for k, pts in enumerate(grid.points):
        out[f"{prefix}_axis_{k}"] = np.asarray(pts, dtype=np.float64)
    return out


@contextlib.contextmanager
def open_archive(path: PathLike, fmt: str, version: int, what: str) -> Iterator[Any]:
    """Opens a cvq ``.npz`` archive and checks its ``format`` tag and ``version``.

    Any way the file can be unreadable, foreign or damaged (including inside the ``with``
    body, e.g. a bad field) becomes a ``ValueError`` that names the file and ``what`` it
    should have been; a missing file stays a ``FileNotFoundError``.
    """
    where = os.fspath(path)
    if not os.path.exists(where):
        raise FileNotFoundError(f"path: no such file {where!r}")
    try:
        with open(where, "rb") as f:
            data = np.load(f, allow_pickle=False)
            if not isinstance(data, np.lib.npyio.NpzFile):
                raise ValueError("it is a single numpy array, not a .npz archive")
            with data:
                if "format" not in data.files or _field(data, "format", _scalar(str)) != fmt:
                    raise ValueError(f"it has no {fmt!r} format tag")
                found = _field(data, "version", _scalar(int))
                if found != version:
                    raise ValueError(f"it has format version {found}; this cvq reads version {version}")
                yield data
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, TypeError, KeyError) as e:
        raise ValueError(f"path: {where!r} is not a {what} file, or is damaged: {e}") from None


def _field(data: Any, key: str, convert: Any) -> Any:
    """Reads one field, turning a damaged one into an error that names it."""
    if key not in data.files:
        raise ValueError(f"the field {key!r} is missing")
    try:
        return convert(data[key])
    except (TypeError, ValueError) as e:
        raise ValueError(f"the field {key!r} is damaged ({e})") from None


def _scalar(kind: Any) -> Any:
    def convert(a: np.ndarray) -> Any:
        if a.ndim != 0:
            raise ValueError(f"expected a scalar, got shape {a.shape}")
        return kind(a.item()) if kind is not str or a.dtype.kind == "U" else _bad_str(a)

    return convert


def _bad_str(a: np.ndarray) -> Any:
    raise ValueError(f"expected a string, got dtype {a.dtype}")


def _vector(a: np.ndarray) -> np.ndarray:
    if a.ndim != 1 or a.dtype.kind not in "fiu":
        raise ValueError(f"expected a 1-D numeric array, got shape {a.shape} and dtype {a.dtype}")
    return a.astype(np.float64)


def _grid_from(prefix: str, data: Any) -> Any:
    from cvq._core import Grid

    axes = []
    while f"{prefix}_axis_{len(axes)}" in data.files:
        axes.append(_field(data, f"{prefix}_axis_{len(axes)}", _vector))
    if not axes:
        raise ValueError(f"the {prefix} grid is missing")
    if _field(data, f"{prefix}_uniform", _scalar(bool)):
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

    with open_archive(path, FORMAT, VERSION, "cvq learner") as data:
        kind = _field(data, "kind", _scalar(str))
        if kind not in ("ContinuousQ", "TabularQ"):
            raise ValueError(f"it holds an unknown learner kind {kind!r}")
        if cls is not None and cls.__name__ not in (kind, "QLearner"):
            raise ValueError(f"it holds a {kind}, not a {cls.__name__}")
        learner = getattr(_core, kind)(
            _grid_from("state", data),
            _grid_from("action", data),
            alpha=_field(data, "alpha", _scalar(float)),
            gamma=_field(data, "gamma", _scalar(float)),
            seed=0,
        )
        learner.q = _field(data, "q", lambda a: np.asarray(a, dtype=np.float64))
        learner.rng_state = _field(data, "rng_state", lambda a: [int(v) for v in a.reshape(4).astype(np.uint64)])
        return learner


def load(path: PathLike) -> Any:
    """Read a ``ContinuousQ`` or ``TabularQ`` saved with ``save``, whichever the file holds."""
    return load_learner(path)
