"""Collection in seeded streams (`cvq.streams.collect_streams`): the same data set for the same
seed and streams whatever the processes, merged in stream order, one stream is `collect`."""
import functools
import os
import signal
import subprocess
import sys
import textwrap
import time

import gymnasium as gym
import numpy as np
import pytest

from cvq.data import collect
from cvq.paper import experiment
from cvq.paper.args import Args
from cvq.streams import collect_streams, merge, stream_frames, stream_seeds

ARRAYS = ("x", "u", "r", "x_next", "terminal", "episode")
STREAM_KEYS = ("streams", "stream_seeds", "stream_frames", "stream_episodes")
pendulum = functools.partial(gym.make, "Pendulum-v1")  # a 200-frame time limit: episodes cut by it


def _same(a, b):
    for k in ARRAYS:
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)


def _ballchase_kwargs():
    args = Args()
    env = experiment.collection_env(args)
    probe = experiment.make_agent(env, "cvq", args)
    env.close()
    return functools.partial(experiment.collection_env, args), dict(
        state_grid=probe.state_grid, timing=probe.timing_spec, collection=experiment.collection_spec(args),
        action_grid=probe.action_grid, info_flags=experiment.TASK_FLAGS)


def test_one_stream_is_collect_bit_for_bit():
    make, kw = _ballchase_kwargs()
    env = make()
    old = collect(env, 2_000, seed=4, **kw)
    env.close()
    new = collect_streams(make, 2_000, streams=1, seed=4, **kw)
    _same(old, new)
    assert len(old) > 100
    assert {k: v for k, v in new.meta.items() if k not in STREAM_KEYS} == old.meta
    assert new.meta["streams"] == 1 and new.meta["stream_seeds"] == [4]


def test_two_streams_same_seed_same_data_in_one_process_or_two():
    make, kw = _ballchase_kwargs()
    two = collect_streams(make, 1_200, streams=2, workers=2, seed=1, **kw)
    again = collect_streams(make, 1_200, streams=2, workers=2, seed=1, **kw)
    here = collect_streams(make, 1_200, streams=2, workers=1, seed=1, **kw)  # what cvq study's runs do
    _same(two, again)
    _same(two, here)
    assert two.meta == again.meta == here.meta
    other = collect_streams(make, 1_200, streams=2, workers=1, seed=2, **kw)
    assert not np.array_equal(other.u[:50], two.u[:50])


def test_merge_puts_stream_k_after_streams_before_it():
    seeds, shares = stream_seeds(7, 3), stream_frames(1_001, 3)
    assert shares == [334, 334, 333] and seeds[0] == 7 and len(set(seeds)) == 3
    assert stream_seeds(7, 2) == seeds[:2]  # a stream's seed does not depend on the count
    merged = collect_streams(pendulum, 1_001, streams=3, workers=1, seed=7, timing=False)
    parts = []
    for n, s in zip(shares, seeds):
        env = pendulum()
        parts.append(collect(env, n, seed=s, timing=False))
        env.close()
    starts = np.cumsum([0] + [len(p) for p in parts])
    offset = 0
    for k, p in enumerate(parts):
        rows = slice(starts[k], starts[k + 1])
        for name in ARRAYS[:-1]:
            np.testing.assert_array_equal(getattr(merged, name)[rows], getattr(p, name))
        np.testing.assert_array_equal(merged.episode[rows], p.episode + offset)
        offset += p.meta["episodes_started"]
    assert not np.array_equal(parts[0].x[:20], parts[1].x[:20])


def test_stream_zero_is_the_start_of_the_single_stream():
    whole = collect_streams(pendulum, 600, streams=1, seed=3, timing=False)
    halves = collect_streams(pendulum, 600, streams=2, workers=1, seed=3, timing=False)
    first = halves.meta["stream_frames"][0]
    np.testing.assert_array_equal(halves.x[:first], whole.x[:first])
    np.testing.assert_array_equal(halves.u[:first], whole.u[:first])
    assert not np.array_equal(halves.u[first:], whole.u[first:])


def test_merged_metadata_counts_every_stream():
    make, kw = _ballchase_kwargs()
    data = collect_streams(make, 1_500, streams=3, workers=1, seed=0, **kw)
    meta = data.meta
    assert meta["seed"] == 0 and meta["frames"] == 1_500 == sum(meta["stream_frames"])
    assert meta["episodes_started"] == sum(meta["stream_episodes"])
    assert sum(meta["fire_reasons"].values()) == len(data)  # every experience ended for one reason
    assert meta["fire_reasons"]["terminal"] == int(data.terminal.sum())
    assert meta["episodes_terminated"] + meta["episodes_truncated"] <= meta["episodes_started"]
    bounds = np.cumsum(meta["stream_episodes"])
    assert data.episode.max() < meta["episodes_started"] and np.all(np.diff(data.episode) >= 0)
    parts = []  # each stream's episodes lie in its own range
    for n, s in zip(meta["stream_frames"], meta["stream_seeds"]):
        env = make()
        parts.append(collect(env, n, seed=s, **kw))
        env.close()
    rows = np.cumsum([0] + [len(p) for p in parts])
    for k in range(3):
        ep = data.episode[rows[k]:rows[k + 1]]
        assert ep.min() >= (bounds[k - 1] if k else 0) and ep.max() < bounds[k]
    for flag in experiment.TASK_FLAGS:
        for count in ("frames", "episodes", "terminated_episodes"):
            assert meta["info_flags"][flag][count] == sum(p.meta["info_flags"][flag][count] for p in parts)
    assert meta["collection"] == parts[0].meta["collection"] and meta["timeout"] == parts[0].meta["timeout"]


@pytest.mark.parametrize("kw, error, needle", [
    (dict(streams=0), ValueError, "streams must be >= 1"),
    (dict(streams=1.5), TypeError, "streams must be an int"),
    (dict(streams=True), TypeError, "streams must be an int"),
    (dict(streams=11), ValueError, "streams=11 is more than frames=10"),
    (dict(workers=0), ValueError, "workers must be >= 1"),
    (dict(seed=-1), ValueError, "seed must be an int >= 0"),
    (dict(frames=0), ValueError, "frames must be >= 1"),
    (dict(explore="greedy"), ValueError, "explore must be one of"),  # collect's own checks
])
def test_bad_input_names_the_argument(kw, error, needle):
    frames = kw.pop("frames", 10)
    with pytest.raises(error, match=needle):
        collect_streams(pendulum, frames, **kw, timing=False)


def test_a_factory_must_be_a_picklable_callable():
    env = pendulum()
    with pytest.raises(TypeError, match="make_env must be a callable returning an env"):
        collect_streams(env, 10, timing=False)
    env.close()
    with pytest.raises(TypeError, match="make_env must be picklable"):
        collect_streams(lambda: gym.make("Pendulum-v1"), 10, streams=2, workers=2, timing=False)
    # one process needs no pickling: a lambda is fine there
    data = collect_streams(lambda: gym.make("Pendulum-v1"), 10, streams=2, workers=1, timing=False)
    assert len(data) == 10 and data.meta["stream_frames"] == [5, 5]


def test_merge_refuses_nothing_to_merge():
    with pytest.raises(ValueError, match="no data sets"):
        merge([])


@pytest.mark.parametrize("kw, needle", [
    (dict(collect_streams=0), "collect_streams must be >= 1"),
    (dict(collect_streams=5, collect_frames=4), "collect_streams must be at most collect_frames=4"),
])
def test_the_pipeline_checks_its_stream_count(kw, needle):
    with pytest.raises(ValueError, match=needle):
        experiment.check(Args.quick(**kw))


def test_the_pipeline_collects_the_same_data_on_one_process_or_two(tmp_path):
    runs = []
    for workers in (1, 2):
        args = Args.quick(collect_frames=1_500, seed=2, progress=False, workers=workers)
        runs.append(experiment.collect_data(experiment.Run(args, out=tmp_path / str(workers), quiet=True)))
    _same(*runs)
    assert runs[0].meta["streams"] == 2 and runs[0].meta == runs[1].meta


@pytest.mark.slow  # signals, as test_study's
@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_ctrl_c_leaves_no_worker_running(tmp_path):
    psutil = pytest.importorskip("psutil")
    script = textwrap.dedent("""
        import functools, gymnasium as gym
        from cvq.streams import collect_streams
        if __name__ == "__main__":
            collect_streams(functools.partial(gym.make, "Pendulum-v1"), 10**8, streams=2, workers=2, timing=False)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.monotonic()
    while len(psutil.Process(proc.pid).children(recursive=True)) < 2:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < 120
        time.sleep(0.1)
    time.sleep(2)  # the workers are collecting
    kids = psutil.Process(proc.pid).children(recursive=True)
    os.kill(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode != 0 and "KeyboardInterrupt" in err
    time.sleep(1)
    assert not [k for k in kids if k.is_running() and k.status() != "zombie"], "workers left running"
