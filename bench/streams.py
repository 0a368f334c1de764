"""Speed of the pipeline's collection in seeded streams: one stream in this process (``collect``,
the baseline) against ``--streams`` streams on ``--workers`` processes
(``cvq.streams.collect_streams``), measured in one run, at ``cvq reproduce``'s collection settings.

    python bench/streams.py [--frames 40000] [--streams 2] [--workers 2] [--seed 0]

Prints the wall time of each, frames per second, the ratio (streams / baseline; the ideal on
2 idle cores is 1/2 plus the workers' start), and the load average before and after: a loaded
machine slows the streamed run more than the baseline (it needs two free cores). Beside the wall
times, CPU times: the baseline's (this process) and the workers' per stream (their sum over the
streams, ``RUSAGE_CHILDREN``), which a shared machine inflates far less: on idle cores the
streamed run's wall time is about one stream's CPU time plus the workers' start.
Target: the main job (``cvq reproduce``) at most 150 s on a quiet 2-core machine, of which
collection is the largest stage (docs/reproduction.md, "Collection on both cores").
"""
from __future__ import annotations

import argparse
import functools
import os
import resource
import time

from cvq.data import collect
from cvq.paper import experiment
from cvq.paper.args import Args
from cvq.streams import collect_streams


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=40_000)
    p.add_argument("--streams", type=int, default=2)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    args = Args(seed=a.seed)
    env = experiment.collection_env(args)
    probe = experiment.make_agent(env, "cvq", args)
    kw = dict(state_grid=probe.state_grid, timing=probe.timing_spec, collection=experiment.collection_spec(args),
              action_grid=probe.action_grid, info_flags=experiment.TASK_FLAGS)
    load0 = os.getloadavg()[0]
    t, c = time.perf_counter(), time.process_time()
    one = collect(env, a.frames, seed=a.seed, **kw)
    base_s, base_cpu = time.perf_counter() - t, time.process_time() - c
    env.close()
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    many = collect_streams(functools.partial(experiment.collection_env, args), a.frames, streams=a.streams,
                           workers=a.workers, seed=a.seed, **kw)
    streams_s = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    stream_cpu = (after.ru_utime + after.ru_stime - children.ru_utime - children.ru_stime) / a.streams
    load1 = os.getloadavg()[0]
    print(f"{a.frames} frames, load average {load0:.2f} before, {load1:.2f} after")
    print(f"  1 stream, this process:            {base_s:7.1f} s  {a.frames / base_s:8.0f} frames/s  "
          f"{len(one)} experiences, CPU {base_cpu:.1f} s")
    print(f"  {a.streams} streams, {a.workers} worker process(es): {streams_s:7.1f} s  "
          f"{a.frames / streams_s:8.0f} frames/s  {len(many)} experiences, CPU per stream {stream_cpu:.1f} s"
          + ("" if a.workers > 1 else " (in this process: not measured)"))
    print(f"  ratio streams / 1 stream: wall {streams_s / base_s:.2f} (speed-up {base_s / streams_s:.2f}x)"
          + (f", CPU per stream {stream_cpu / base_cpu:.2f}" if a.workers > 1 else ""))


if __name__ == "__main__":
    main()
