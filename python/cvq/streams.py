"""Collection on several cores: :func:`collect_streams` splits :func:`cvq.data.collect`'s frame
budget into seeded streams, each in its own process, and merges them in a fixed order.

A *stream* is one :func:`cvq.data.collect` call on a fresh env from ``make_env`` (a picklable
callable returning an env), with its share of the frames and its own seed. Stream 0 takes the
seed itself, stream ``k >= 1`` the ``k``-th child of ``numpy.random.SeedSequence(seed)``
(:func:`stream_seeds`), so one stream is exactly ``collect(make_env(), frames, seed=seed, ...)``
and a stream's seed does not depend on how many streams there are. Episodes and update
intervals stay whole inside a stream (each stream drops its own interval still open at the end,
as ``collect`` does). The merge (:func:`merge`) puts stream 0's experiences first, then stream
1's, ...: the same seed and the same number of streams give the same data set bit for bit,
whether the streams run in 1 process or in many, in whatever order they finish.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import signal
from typing import Any, Callable, Dict, List, Optional, Sequence

import gymnasium
import numpy as np

from cvq.data import Dataset, collect
from cvq.rollout import progress_bar
from cvq.errors import count

__all__ = ["collect_streams", "stream_seeds", "stream_frames", "merge", "ADDITIVE_META"]

#: the ``meta`` entries of :func:`cvq.data.collect` that count something: summed by :func:`merge`
#: (dicts of counts key by key); every other entry is a setting, the same in every stream
ADDITIVE_META = ("frames", "episodes_started", "episodes_terminated", "episodes_truncated", "fire_reasons",
                 "info_flags")
_TICK = 256  # frames between two progress reports of a stream


def _count(value: Any, name: str) -> int:
    return count(value, name, where=f"collect_streams: {name}")


def stream_seeds(seed: Optional[int], streams: int) -> List[int]:
    """The seed of each stream: ``seed`` for stream 0, then the first 32-bit word of the
    ``k``-th child of ``SeedSequence(seed)`` for stream ``k`` (``seed=None``: fresh entropy)."""
    streams = _count(streams, "streams")
    if seed is None:
        seed = int(np.random.SeedSequence().generate_state(1)[0])
    elif isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"collect_streams: seed must be an int >= 0 or None, got {seed!r}")
    children = np.random.SeedSequence(int(seed)).spawn(streams)
    return [int(seed)] + [int(c.generate_state(1)[0]) for c in children[1:]]


def stream_frames(frames: int, streams: int) -> List[int]:
    """Each stream's share of ``frames``: as even as can be, the first ones one frame longer."""
    frames, streams = _count(frames, "frames"), _count(streams, "streams")
    if streams > frames:
        raise ValueError(f"collect_streams: streams={streams} is more than frames={frames} (a stream "
                         f"needs at least one frame)")
    return [frames // streams + (k < frames % streams) for k in range(streams)]


def _sum_counts(values: Sequence[Any]) -> Any:
    if isinstance(values[0], dict):
        keys = list(dict.fromkeys(k for v in values for k in v))
        return {k: _sum_counts([v[k] for v in values if k in v]) for k in keys}
    return sum(values)


def merge(parts: Sequence[Dataset], seed: Optional[int] = None) -> Dataset:
    """One data set of ``parts`` (the streams, in order): their experiences one after the other,
    stream ``k``'s episodes numbered after those started in streams ``0..k-1``.

    ``meta``: the :data:`ADDITIVE_META` counts summed; ``seed`` (the one the stream seeds came
    from); ``streams`` (how many), ``stream_seeds``, ``stream_frames`` and
    ``stream_episodes`` (episodes started in each); every other entry is stream 0's when all
    streams agree on it, else the list of the streams' values."""
    if not parts:
        raise ValueError("merge: no data sets to merge")
    metas = [p.meta for p in parts]
    offsets = np.cumsum([0] + [int(m["episodes_started"]) for m in metas[:-1]])
    meta: Dict[str, Any] = {}
    for key in dict.fromkeys(k for m in metas for k in m):
        values = [m.get(key) for m in metas]
        if key in ADDITIVE_META:
            meta[key] = _sum_counts(values)
        else:
            meta[key] = values[0] if all(v == values[0] for v in values) else values
    meta.update({"seed": seed, "streams": len(parts), "stream_seeds": [m.get("seed") for m in metas],
                 "stream_frames": [m.get("frames") for m in metas],
                 "stream_episodes": [m.get("episodes_started") for m in metas]})
    return Dataset(np.concatenate([p.x for p in parts]), np.concatenate([p.u for p in parts]),
                   np.concatenate([p.r for p in parts]), np.concatenate([p.x_next for p in parts]),
                   np.concatenate([p.terminal for p in parts]),
                   np.concatenate([p.episode + off for p, off in zip(parts, offsets)]), meta)


class _FrameTicks(gymnasium.Wrapper):
    """Reports every ``_TICK`` frames to ``tick(frames)``, for the progress bar; changes nothing."""

    def __init__(self, env: Any, tick: Callable[[int], None]) -> None:
        super().__init__(env)
        self._tick, self._frames = tick, 0

    def step(self, action: Any):
        out = self.env.step(action)
        self._frames += 1
        if self._frames % _TICK == 0:
            self._tick(_TICK)
        return out


def _stream(job: tuple, tick: Optional[Callable[[int], None]] = None) -> Dataset:
    """One stream: ``collect`` on a fresh env of the job's factory, the env closed afterwards."""
    make_env, frames, seed, kwargs = job
    env = make_env()
    try:
        driven = env if tick is None else _FrameTicks(env, tick)
        return collect(driven, frames, seed=seed, progress=False, **kwargs)
    finally:
        env.close()


_done: Any = None  # a worker's view of the shared frame counts (one per stream)


def _init_worker(done: Any) -> None:
    global _done
    _done = done
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C goes to the parent, which ends the pool


def _pooled_stream(indexed: tuple) -> Dataset:
    k, job = indexed

    def tick(n: int) -> None:
        _done[k] += n

    return _stream(job, tick)


def _picklable(what: str, value: Any) -> None:
    try:
        pickle.dumps(value)
    except Exception as e:
        raise TypeError(f"collect_streams: {what} must be picklable to run the streams in worker processes "
                        f"(a module-level function or a functools.partial of one; or workers=1): {e}") from None


def collect_streams(make_env: Callable[[], Any], frames: int, *, streams: int = 2, workers: Optional[int] = None,
                    seed: Optional[int] = 0, progress: bool = False, desc: str = "collect",
                    **collect_kwargs: Any) -> Dataset:
    """:func:`cvq.data.collect`'s ``frames`` split into ``streams`` seeded streams, run in up to
    ``workers`` processes, merged in stream order (see the module docstring).

    Parameters
    ----------
    make_env
        A callable of no arguments returning a fresh env, e.g.
        ``functools.partial(gymnasium.make, "cvq/BallChase-v0", camera="analytic")``; picklable
        when the streams run in worker processes. Each stream makes, drives and closes its own.
    frames
        The frame budget, split as evenly as can be (:func:`stream_frames`).
    streams
        How many streams: 1 is ``collect(make_env(), frames, seed=seed, ...)`` exactly.
    workers
        At most this many processes (``spawn``, the pool of the paper's batch); None: one per
        stream up to the machine's cores; 1, or a daemonic caller (a pool worker), runs the
        streams one after the other in this process. The data set is the same either way.
    seed
        The seed the streams' seeds come from (:func:`stream_seeds`).
    progress
        One progress bar over all the streams' frames (off by default).
    collect_kwargs
        The rest of :func:`cvq.data.collect`'s arguments (``state_grid``, ``timing``,
        ``collection``, ``action_grid``, ``info_flags``, ...), the same for every stream.

    Returns the merged :class:`cvq.data.Dataset` (:func:`merge`'s ``meta``). As with any
    ``spawn`` pool, a script that calls this with ``workers > 1`` needs its top level under
    ``if __name__ == "__main__":``. Ctrl-C ends the worker processes before it propagates.
    """
    if not callable(make_env):
        raise TypeError(f"collect_streams: make_env must be a callable returning an env (e.g. functools.partial("
                        f"gymnasium.make, env_id)), got {type(make_env).__name__}")
    workers = None if workers is None else _count(workers, "workers")
    shares, seeds = stream_frames(frames, streams), stream_seeds(seed, streams)
    jobs = [(make_env, n, s, collect_kwargs) for n, s in zip(shares, seeds)]
    processes = min(len(jobs), workers or os.cpu_count() or 1)
    if mp.current_process().daemon:
        processes = 1
    if processes > 1:
        _picklable("make_env", make_env)
        _picklable("collect's arguments", collect_kwargs)
    bar = progress_bar(progress, int(frames), desc, "frame")
    try:
        parts = _run_pooled(jobs, processes, bar) if processes > 1 else _run_here(jobs, bar)
        if bar is not None:
            bar.update(int(frames) - bar.n)  # the frames since each stream's last report
    finally:
        if bar is not None:
            bar.close()
    return merge(parts, seed)


def _run_here(jobs: List[tuple], bar: Any) -> List[Dataset]:
    tick = None if bar is None else bar.update
    return [_stream(job, tick) for job in jobs]


def _run_pooled(jobs: List[tuple], processes: int, bar: Any) -> List[Dataset]:
    ctx = mp.get_context("spawn")
    done = ctx.RawArray("q", len(jobs))
    with ctx.Pool(processes, initializer=_init_worker, initargs=(done,)) as pool:
        result = pool.map_async(_pooled_stream, list(enumerate(jobs)), chunksize=1)
        while not result.ready():
            result.wait(0.25)
            if bar is not None:
                bar.update(sum(done) - bar.n)
        return result.get()  # in the order of the jobs, whatever the order they finished in
