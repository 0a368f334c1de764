"""The loops of the pipeline's longest stages, checked against the generic ones they stand for:
:func:`cvq.data.collect`'s own frame loop against :func:`cvq.rollout.rollout` with a segmenter,
and the batch's envs kept from chunk to chunk against a fresh env for every start."""
from __future__ import annotations

import gymnasium
import numpy as np
import pytest

from cvq.collection import CollectionSpec
from cvq.data import Dataset, _random_actions, collect, np_random
from cvq.envs.collection import BallChaseCollection
from cvq.paper import evaluation
from cvq.paper.args import Args
from cvq.paper.experiment import TASK_FLAGS, make_agent
from cvq.rollout import SingleEnvLoop, rollout
from cvq.timing import TimingSpec


def rollout_collect(env, frames: int, *, seed: int, state_grid, timing: TimingSpec, collection: CollectionSpec,
                    action_grid=None, env_action=lambda a: a.astype(np.float32)) -> Dataset:
    """``collect``'s data set the generic way: rollout on a SingleEnvLoop, one segmenter."""
    choose = _random_actions(env, collection.explore, action_grid, np_random(seed))
    rows, episode = [], 0
    with collection.exploring(env, seed) as explored:
        loop = SingleEnvLoop(explored)
        steps = rollout(loop, loop.reset(seed), choose, segmenters=[timing.segmenter(state_grid)],
                        env_action=env_action)
        for _ in range(frames):
            step = next(steps)
            rows += [(*exp, episode) for _, exp, _ in step.closed]
            episode += bool(step.terminated[0] or step.truncated[0])
    x, u, r, xn, term, ep = (np.array(c) for c in zip(*rows))
    return Dataset(x, u, r, xn, term, ep)


@pytest.fixture(scope="module")
def chase_env():
    env = evaluation.make_env("analytic")  # with gymnasium's wrappers: the time limit truncates
    yield env
    env.close()


def assert_same_data(a: Dataset, b: Dataset) -> None:
    for name in ("x", "u", "r", "x_next", "terminal", "episode"):
        got, want = getattr(a, name), getattr(b, name)
        assert got.dtype == want.dtype and got.shape == want.shape, name
        np.testing.assert_array_equal(got, want, err_msg=name)


@pytest.mark.parametrize("collection", [BallChaseCollection(),
                                        BallChaseCollection(explore="mixture", terminate_on_goal=True, goal_starts=0.5),
                                        CollectionSpec()], ids=["recommended", "terminal-mixture", "uniform"])
def test_collect_gives_the_data_set_of_the_generic_rollout(chase_env, collection):
    agent = make_agent(chase_env, "cvq", Args())
    kw = dict(state_grid=agent.state_grid, timing=agent.timing_spec, collection=collection,
              action_grid=agent.action_grid)
    data = collect(chase_env, 3000, seed=7, info_flags=TASK_FLAGS, **kw)
    assert len(data) > 100 and data.meta["episodes_started"] > 1
    assert_same_data(data, rollout_collect(chase_env, 3000, seed=7, **kw))


def test_collect_of_a_discrete_env_every_frame_gives_the_generic_rollout():
    env = gymnasium.make("CartPole-v1")
    spec = TimingSpec(enabled=False)
    data = collect(env, 2000, seed=3, timing=spec)
    assert data.terminal.sum() > 10
    assert_same_data(data, rollout_collect(env, 2000, seed=3, state_grid=None, timing=spec,
                                           collection=CollectionSpec(),
                                           env_action=lambda a: np.rint(a[:, 0]).astype(np.int64)))
    env.close()


def test_the_batch_keeps_its_env_and_gives_each_start_a_fresh_envs_numbers(analytic_env, tmp_path):
    args = Args(seed=1)
    agent = make_agent(analytic_env, "cvq", args)
    agent.fit(collect(analytic_env, 3000, seed=1, state_grid=agent.state_grid, timing=agent.timing_spec,
                      action_grid=agent.action_grid), max_sweeps=20)
    tabular = make_agent(analytic_env, "tabular", args)
    paths = {"cvq": agent.save(tmp_path / "cvq.npz"), "tabular": tabular.save(tmp_path / "tabular.npz")}
    starts = evaluation.start_list(1, 5, 2.0, 20.0)
    got = evaluation.evaluate_batches(paths, starts, camera="analytic", goal_tolerance=None, frames=90,
                                      workers=1, progress=False, chunk=2)
    assert list(got) == ["cvq", "tabular"] and not evaluation._ENVS  # closed once done
    for name, path in paths.items():
        want = []
        for s in starts:
            env = evaluation.make_env("analytic")  # a fresh env for every start
            policy = type(agent).load(path)
            want.append(evaluation.run_stats(evaluation.run_policy(
                env, policy, seed=s["seed"], distance=s["ball_distance"], bearing=s["ball_bearing"], frames=90,
                goal_tolerance=evaluation.goal_tolerance_of(env)), evaluation.fps_of(env)))
            env.close()
        assert got[name] == want
    assert len({s["frames"] for s in got["cvq"]} | {s["success"] for s in got["cvq"]}) > 1  # the runs differ
