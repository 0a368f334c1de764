"""Saving and loading: one ``.npz`` format for learners, agents and data sets.

Every object cvq saves gives its whole state with ``__getstate__()`` (a dict of scalars,
strings and numpy arrays) and rebuilds from it with ``from_state(state)``; ``pickle`` and
``copy`` go through the same pair. :func:`save` writes that dict as a numpy ``.npz`` archive
(nothing pickled, so loading a file runs no code from it) with three more fields:

=================  =============================================================
key                contents
=================  =============================================================
``format``         ``"cvq.learner"``, ``"cvq.agent"`` or ``"cvq.dataset"``
``version``        the format version, currently 2
``cvq_version``    the version of cvq that wrote the file
=================  =============================================================

A learner's fields are those of ``QLearner.__getstate__`` (``kind``, ``alpha``, ``gamma``,
``q``, ``state_axis_<k>``, ``state_uniform``, ``action_axis_<k>``, ``action_uniform``). An
agent's are its ``settings`` (JSON) and its learner's fields under the prefix ``learner/``.
A data set's are ``x``, ``u``, ``r``, ``x_next``, ``terminal``, ``episode`` and ``meta``
(JSON). One suffix rule for all: a path with a suffix is written as it is (``agent.npz``, or
the ``.zip`` names SB3's callbacks give: the file is the same ``.npz`` archive, itself a zip
file), a path without suffix gets ``.npz`` added (the path returned says so).

Files of format version 1 (cvq 0.1: ``cvq.learner``, ``cvq-agent``, ``cvq-dataset``) still
load; a file from a newer cvq fails with a message that names the version that wrote it.
"""
from __future__ import annotations

import io
import json
import os
import secrets
from pathlib import Path
from typing import Any, Callable, Dict, Optional, Union

import numpy as np

from cvq import _core
from cvq.errors import argument_error

__all__ = ["save", "load", "register", "write_atomic", "VERSION", "PathLike"]

VERSION = 2
PathLike = Union[str, "os.PathLike[str]"]

#: format tag -> how to rebuild an object from its state; filled by ``register``.
_READERS: Dict[str, Callable[[Dict[str, Any]], Any]] = {"cvq.learner": _core.QLearner.from_state}
#: Python class -> its format tag.
_FORMATS: Dict[type, str] = {}
#: format tag -> what a user calls it, for messages.
_NAMES: Dict[str, str] = {"cvq.learner": "cvq learner"}
#: version-1 tags and how to bring their fields to version 2.
_LEGACY = {"cvq.learner": "cvq.learner", "cvq-agent": "cvq.agent", "cvq-dataset": "cvq.dataset"}


def register(fmt: str, cls: type, name: str) -> None:
    """Make ``cls`` (with ``__getstate__`` and a ``from_state`` classmethod) saveable as
    ``fmt``; ``name`` is what messages call such a file ("cvq agent")."""
    _READERS[fmt] = cls.from_state  # type: ignore[attr-defined]
    _FORMATS[cls] = fmt
    _NAMES[fmt] = name


def _format_of(obj: Any) -> str:
    if isinstance(obj, _core.QLearner):
        return "cvq.learner"
    for cls, fmt in _FORMATS.items():
        if isinstance(obj, cls):
            return fmt
    raise TypeError(f"obj: cvq saves learners, agents and data sets, not {type(obj).__name__}")


def npz_path(path: PathLike) -> Path:
    """The file :func:`save` writes for ``path``: ``path`` itself when it has a suffix, whatever
    it is (SB3's callbacks name their files ``rl_model_1000_steps.zip``: the file named is the
    file written, never renamed), ``path`` + ``.npz`` when it has none. The content is the same
    ``.npz`` archive (a zip file) under any name."""
    p = Path(os.fspath(path))
    return p if p.suffix else p.with_name(p.name + ".npz")


def to_json(value: Any) -> str:
    """JSON of settings and meta data; numpy scalars and arrays become plain values."""
    def plain(o: Any) -> Any:
        if isinstance(o, (np.generic, np.ndarray)):
            return o.tolist()
        raise TypeError(f"{type(o).__name__} is not JSON serializable")
    return json.dumps(value, default=plain)


def save(obj: Any, path: PathLike) -> Path:
    """Write a learner, an agent or a data set to ``path``: a ``.npz`` archive, under the name
    given, ``.npz`` added when ``path`` has no suffix (see :func:`npz_path`).

    The file is written next to its destination and moved into place, so an interrupted
    save leaves any previous file whole. Returns the path written. Raises ``TypeError`` for
    another kind of object and ``OSError`` when the file cannot be written.
    """
    fmt = _format_of(obj)
    out = npz_path(path)
    fields = {k: np.asarray(v) for k, v in obj.__getstate__().items()}
    write_atomic(out, lambda f: np.savez_compressed(
        f, format=np.array(fmt), version=np.array(VERSION), cvq_version=np.array(_core.__version__), **fields))
    return out


def write_atomic(path: PathLike, data: Union[bytes, Callable[[Any], Any]]) -> Path:
    """Write ``data`` (bytes, or a function that writes to a binary file) to ``path`` through a
    temporary file in the same folder, flushed to disk, then ``os.replace``: a reader sees the old
    file or the whole new one, never a part. Parent folders are created; the file gets the mode a
    plain ``open`` would (``0o666`` less the umask, applied by the kernel), not ``mkstemp``'s 0600.
    Returns the path.
    """
    out = Path(os.fspath(path))
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _create_temporary(out)
    try:
        with os.fdopen(fd, "wb") as f:
            if isinstance(data, (bytes, bytearray, memoryview)):
                f.write(data)
            else:
                data(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, out)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return out


def _create_temporary(out: Path) -> "tuple[int, str]":
    """A new, exclusively created file beside ``out``, opened with mode 0o666 so that the umask
    applies as for ``open`` (reading the umask would mean setting it, for every thread)."""
    for _ in range(100):
        tmp = str(out.with_name(f".{out.name}.{secrets.token_hex(6)}.tmp"))
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"path: no free temporary name beside {os.fspath(out)!r}")


def _registered_format(cls: type) -> Optional[str]:
    if issubclass(cls, _core.QLearner):
        return "cvq.learner"
    return next((fmt for c, fmt in _FORMATS.items() if issubclass(cls, c)), None)


def load(path: PathLike, expect: Optional[type] = None) -> Any:
    """Read what :func:`save` wrote: a learner, an agent or a data set, whichever the file holds.

    ``expect`` (a class, e.g. ``cvq.ContinuousQ`` or ``cvq.Agent``) makes any other content an
    error. Raises ``FileNotFoundError`` if there is no file, and :class:`cvq.ArgumentError` (a
    ``ValueError`` whose ``arg`` is ``"path"``, naming the file and what is wrong, the error that
    reading met chained as its ``__cause__``) for any file that is not a cvq file, is damaged
    (whatever zipfile, zlib or numpy make of it), cannot be read, or holds something else. A
    path without suffix that names no file is read with ``.npz`` added, as :func:`save` wrote it.
    """
    where = os.fspath(path)
    if not os.path.exists(where) and not Path(where).suffix and os.path.exists(npz_path(where)):
        where = os.fspath(npz_path(where))  # the suffix save adds
    if not os.path.exists(where):
        raise FileNotFoundError(f"path: no such file {where!r}")
    expected = None if expect is None else _registered_format(expect)
    what = _NAMES.get(expected or "", "cvq")
    try:
        with open(where, "rb") as f:
            fmt, state = _read(f)
        # a subclass of the expected class is rebuilt as that subclass
        reader = expect.from_state if expected == fmt else _READERS[fmt]  # type: ignore[union-attr]
        obj = reader(state)
    except Exception as e:  # a damaged archive fails in zipfile, zlib, numpy's header parser or a reader
        cause = f"{type(e).__name__}: {e}" if not isinstance(e, ValueError) else str(e)
        raise argument_error("path", f"{where!r} is not a {what} file, or is damaged ({cause})") from e
    if expect is not None and not isinstance(obj, expect):
        raise argument_error("path", f"{where!r} holds a {type(obj).__name__}; expected {expect.__name__}")
    return obj


def _read(f: Any) -> "tuple[str, Dict[str, Any]]":
    """The format tag and the state fields of an open archive, brought to this version."""
    data = np.load(f, allow_pickle=False)
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise ValueError("it is a single numpy array, not a .npz archive")
    with data:
        fields = {k: _plain(data[k]) for k in data.files}
    fmt = fields.pop("format", None)
    version = fields.pop("version", None)
    written_by = fields.pop("cvq_version", None)
    if not isinstance(fmt, str) or not fmt.startswith("cvq"):
        raise ValueError("it has no cvq format tag")
    if not isinstance(version, int) or isinstance(version, bool):
        raise ValueError(f"its 'version' field is damaged ({version!r})")
    if version > VERSION:
        by = f"cvq {written_by}" if isinstance(written_by, str) else "a newer cvq"
        raise ValueError(f"it was written by {by} (format version {version}); this cvq "
                         f"{_core.__version__} reads format versions 1 to {VERSION}")
    if not ((version == 1 and fmt in _LEGACY) or (version >= 2 and fmt in _READERS)):
        raise ValueError(f"its format tag {fmt!r} and format version {version} do not go together")
    if version >= 2 and not isinstance(written_by, str):
        raise ValueError(f"its 'cvq_version' field is missing or damaged ({written_by!r})")
    if version == 1:
        return _LEGACY[fmt], _upgrade_v1(_LEGACY[fmt], fields)
    return fmt, fields


def _plain(a: np.ndarray) -> Any:
    """0-d arrays become Python scalars (strings, numbers, bools); others stay arrays."""
    return a.item() if a.ndim == 0 else a


def _upgrade_v1(fmt: str, fields: Dict[str, Any]) -> Dict[str, Any]:
    """cvq 0.1's files: learners kept an exploration generator's state, agents nested the
    learner's file as bytes; data sets had today's fields."""
    if fmt == "cvq.learner":
        fields.pop("rng_state", None)
    elif fmt == "cvq.agent":
        blob = fields.pop("learner", None)
        if not isinstance(blob, np.ndarray):
            raise ValueError("the field 'learner' is missing or damaged")
        _, learner = _read(io.BytesIO(blob.tobytes()))
        fields.update({f"learner/{k}": v for k, v in learner.items()})
    return fields


def state_json(state: Dict[str, Any], key: str) -> Any:
    """A JSON field of a state, or a ValueError naming it."""
    try:
        return json.loads(state[key])
    except KeyError:
        raise ValueError(f"{key}: missing from the state") from None
    except (TypeError, ValueError) as e:
        raise ValueError(f"{key}: damaged ({e})") from None
