"""Speed of the pipeline's collection in seeded streams: one stream in this process (``collect``,
the baseline) against ``--streams`` streams on ``--workers`` processes
(``cvq.streams.collect_streams``), measured in one run, at ``cvq reproduce``'s collection settings.

    python bench/streams.py [--frames 40000] [--streams 2] [--workers 2] [--seed 0]
                            [--floor-frames 20000] [--floor-only]

Prints the wall time of each, frames per second, the ratio (streams / baseline; the ideal on
2 idle cores is 1/2 plus the workers' start), and the load average before and after: a loaded
machine slows the streamed run more than the baseline (it needs two free cores). Beside the wall
times, CPU times: the baseline's (this process) and the workers' per stream (their sum over the
streams, ``RUSAGE_CHILDREN``), which a shared machine inflates far less: on idle cores the
streamed run's wall time is about one stream's CPU time plus the workers' start.
First, the physics floor: one collection of ``--floor-frames`` frames in this process with the
env's pybullet calls timed (the thread's CPU time): a collection frame's cost against the
``stepSimulation`` of the same frames (the floor: what no change outside pybullet's physics can
remove), as a ratio, and the share of the other pybullet calls (the wheels' joint states and
torques, the base poses) and of everything else (the env's and the collection's Python, the
analytic camera).
Target: the main job (``cvq reproduce``) at most 150 s on a quiet 2-core machine, of which
collection is the largest stage (docs/reproduction.md, "Collection on both cores").
"""
from __future__ import annotations

import argparse
import functools
import os
import resource
import time
from typing import Any, Callable, Dict

from cvq.data import collect
from cvq.paper import experiment
from cvq.paper.args import Args
from cvq.streams import collect_streams


#: the pybullet calls of a frame, as :class:`cvq.envs.sim.Sim` binds them
_PYBULLET = ("step", "base_pose", "joint_states", "motors", "quat_matrix", "euler")


def _timed(call: Callable[..., Any], spent: Dict[str, float], name: str) -> Callable[..., Any]:
    def timed(*args: Any, **kwargs: Any) -> Any:
        t = time.thread_time()
        try:
            return call(*args, **kwargs)
        finally:
            spent[name] += time.thread_time() - t
    return timed


def physics_floor(env: Any, frames: int, seed: int, kw: Dict[str, Any]) -> None:
    """A collection of ``frames`` frames on ``env`` with its pybullet calls timed: the frame's
    CPU time against its ``stepSimulation``'s."""
    sim = env.unwrapped.sim
    spent = dict.fromkeys(_PYBULLET, 0.0)
    bound = {name: getattr(sim, name) for name in _PYBULLET}
    for name, call in bound.items():
        setattr(sim, name, _timed(call, spent, name))
    try:
        t = time.thread_time()
        collect(env, frames, seed=seed, **kw)
        total = time.thread_time() - t
    finally:
        for name, call in bound.items():
            setattr(sim, name, call)
    step = spent["step"]
    queries = sum(spent.values()) - step
    print(f"physics floor: {frames} collection frames, thread CPU per frame {1e6 * total / frames:.1f} us, of "
          f"which stepSimulation {1e6 * step / frames:.1f} us")
    print(f"  frame / stepSimulation {total / step:.3f}x: other pybullet calls {queries / step:.3f}x, the rest "
          f"(Python, camera) {(total - step - queries) / step:.3f}x")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=40_000)
    p.add_argument("--streams", type=int, default=2)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--floor-frames", type=int, default=20_000)
    p.add_argument("--floor-only", action="store_true")
    a = p.parse_args()
    args = Args(seed=a.seed)
    env = experiment.collection_env(args)
    probe = experiment.make_agent(env, "cvq", args)
    kw = dict(state_grid=probe.state_grid, timing=probe.timing_spec, collection=experiment.collection_spec(args),
              action_grid=probe.action_grid, info_flags=experiment.TASK_FLAGS)
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    physics_floor(env, a.floor_frames, a.seed, kw)
    if a.floor_only:
        env.close()
        return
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
