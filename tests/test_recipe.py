"""The library's recipe on its own env: `cvq.data.collect` follows BallChase's recommended
collection (the pipeline's stage 1 reads the same one), and the README's agent block reaches the goal."""
import gymnasium as gym
import numpy as np
import pytest

import cvq
from cvq.data import collect
from cvq.envs.collection import BallChaseCollection


def _readme_block(frames, seed, collection=None, anneal=True):
    """The README's agent block on cvq/BallChase-v0 (analytic camera); ``collection`` and
    ``anneal=False`` give the old defaults."""
    env = gym.make("cvq/BallChase-v0", camera="analytic")
    agent = cvq.Agent(env, seed=seed)
    data = collect(env, frames, seed=seed, state_grid=agent.state_grid, action_grid=agent.action_grid,
                   collection=collection)
    agent.fit(data)
    if anneal:
        agent.anneal(data)
    return env, agent, data


def _goal_rate(agent, env, n, seed):
    """SB3's evaluate_policy(agent, env, n)[0]: the goal pays 1 and ends the episode."""
    hits = 0.0
    obs, _ = env.reset(seed=seed)
    for _ in range(n):
        done = False
        while not done:
            obs, r, term, trunc, _ = env.step(agent.predict(obs, deterministic=True)[0])
            hits, done = hits + float(r), term or trunc
        obs, _ = env.reset()
    return hits / n


def test_the_env_recommends_its_collection():
    env = gym.make("cvq/BallChase-v0", camera="analytic")
    spec = env.unwrapped.collection()
    assert isinstance(spec, cvq.CollectionSpec) and spec == BallChaseCollection()
    assert (spec.explore, spec.terminate_on_goal, spec.goal_starts) == ("representative", False, 0.2)
    agent = cvq.Agent(env, seed=0)
    with pytest.raises(ValueError, match="action_grid"):
        collect(env, 10, seed=0, state_grid=agent.state_grid)  # representative actions need the grid
    data = collect(env, 3_000, seed=0, state_grid=agent.state_grid, action_grid=agent.action_grid)
    assert data.meta["collection"]["spec"] == "BallChaseCollection" and data.meta["explore"] == "representative"
    verts = np.asarray(agent.action_grid.vertices)
    assert np.all(data.u[:, None, :] == verts[None], axis=2).any(axis=1).all()
    # the env is as it was: its own episodes end at the goal and start 0.8-3 m away
    assert env.unwrapped.terminate_on_goal and env.unwrapped.start_distance_range == (0.8, 3.0)
    plain = collect(env, 3_000, seed=0, state_grid=agent.state_grid, collection=cvq.CollectionSpec())
    assert plain.meta["explore"] == "uniform" and not np.array_equal(plain.u[:50], data.u[:50])
    env.close()


@pytest.mark.parametrize("bad, match", [(dict(goal_starts=1.5), "goal_starts"), (dict(explore="greedy"), "explore"),
                                        (dict(start_distance_range=(0.1, 3.0)), "start_distance_range")])
def test_collection_settings_are_checked(bad, match):
    with pytest.raises(ValueError, match=match):
        BallChaseCollection(**bad)


def test_the_pipeline_collects_the_recipe(tmp_path):
    """Stage 1 of `cvq reproduce` in one stream is the README's collect on the same seed: one mechanism."""
    from cvq.paper import experiment
    from cvq.paper.args import Args

    args = Args.quick(collect_frames=3_000, seed=3, progress=False, collect_streams=1)
    assert experiment.collection_spec(args) == BallChaseCollection()
    run = experiment.Run(args, out=tmp_path, quiet=True)
    env = experiment.collection_env(args)
    probe = experiment.make_agent(env, "cvq", args)
    env.close()
    _, agent, mine = _readme_block(3_000, 3, anneal=False)
    assert probe.state_grid == agent.state_grid and probe.action_grid == agent.action_grid
    theirs = experiment.collect_data(run)
    for k in ("x", "u", "r", "x_next", "terminal", "episode"):
        np.testing.assert_array_equal(getattr(mine, k), getattr(theirs, k))


@pytest.mark.slow
def test_the_readme_agent_block_reaches_the_goal():
    """The README's block at a third of its frames, seed 0: the goal from most of the env's own
    starts (evaluate_policy's measure), where the old defaults (uniform torques from the env's
    starts, goal terminal, fit alone) reach it from almost none."""
    env, agent, _ = _readme_block(30_000, 0)
    new = _goal_rate(agent, env, 20, seed=1)
    env.close()
    env, agent, _ = _readme_block(30_000, 0, collection=cvq.CollectionSpec(), anneal=False)
    old = _goal_rate(agent, env, 20, seed=1)
    env.close()
    assert new >= 0.6, (new, old)
    assert old <= 0.2, (new, old)
