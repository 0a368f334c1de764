"""``cvq reproduce --task shoot``: the LEM collection, the evaluation protocol, bad input, a quick
run that writes everything, and a learning test (the learned policy scores more often than the
random one from easy starts)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from cvq.envs.ball_chase import BallChaseEnv
from cvq.envs.ball_shoot import BallShootEnv
from cvq.envs.shoot_collection import BallShootCollection, EasyMissions
from cvq.paper import cli
from cvq.paper.args import Args
from cvq.paper.experiment import check, run
from cvq.paper.shoot_eval import HeldRandom, make_shoot_env, run_shot, shoot_starts, summarize_shots


def test_easy_missions_ramp_the_difficulty_and_are_seeded():
    env = BallShootEnv(camera="analytic")
    try:
        def schedule(seed):
            lem = EasyMissions(env, ramp_frames=100, revisit=0.5, seed=seed)
            out = []
            for frames in range(0, 200, 10):
                lem.frames = frames
                out.append(lem.difficulty())
            return out

        a, b, c = schedule(1), schedule(1), schedule(2)
        assert a == b and a != c
        ramp = np.minimum(1.0, np.arange(0, 200, 10) / 100)
        assert all(0.0 <= d <= r + 1e-12 for d, r in zip(a, ramp))
        assert sum(d == r for d, r in zip(a, ramp)) >= 3  # not every one revisits
        assert a[-1] <= 1.0 and max(a[10:]) == 1.0
        lem = EasyMissions(env, ramp_frames=100, revisit=0.0, seed=0)
        _, info = lem.reset(seed=0)
        assert info["difficulty"] == 0.0 and lem.difficulties == [0.0]
        _, info = lem.reset(options={"difficulty": 0.7})  # options given: the schedule stays out
        assert info["difficulty"] == 0.7 and lem.difficulties == [0.0]
    finally:
        env.close()


def test_the_env_recommends_lem_and_collect_follows_it():
    from cvq.agent import Agent
    from cvq.data import collect

    env = make_shoot_env("analytic")
    try:
        spec = env.unwrapped.collection()
        assert isinstance(spec, BallShootCollection) and spec.ramp_frames > 0
        agent = Agent(env.observation_space, env.action_space, state_num=(5, 3, 5, 3), action_num=3)
        data = collect(env, 600, seed=0, state_grid=agent.state_grid, action_grid=agent.action_grid,
                       collection=BallShootCollection(ramp_frames=300))
        assert data.meta["collection"]["spec"] == "BallShootCollection"
        assert data.meta["collection"]["ramp_frames"] == 300 and len(data) > 0
    finally:
        env.close()


@pytest.mark.parametrize("kw, error, needle", [
    (dict(ramp_frames=-1), ValueError, "ramp_frames"),
    (dict(ramp_frames=1.5), ValueError, "ramp_frames"),
    (dict(revisit=1.2), ValueError, "revisit"),
    (dict(explore="greedy"), ValueError, "explore"),
])
def test_bad_collection_spec(kw, error, needle):
    with pytest.raises(error, match=needle):
        BallShootCollection(**kw)


def test_the_shoot_collection_refuses_another_env():
    env = BallChaseEnv(camera="analytic")
    try:
        with pytest.raises(TypeError, match="BallShoot"):
            with BallShootCollection().exploring(env, 0):
                pass
    finally:
        env.close()


def test_the_starts_are_fixed_and_spread_over_the_difficulties():
    starts = shoot_starts(3, 50)
    assert starts == shoot_starts(3, 50) and len({s["seed"] for s in starts}) == 50
    assert [s["difficulty"] for s in starts] == pytest.approx(np.linspace(0, 1, 50).tolist())
    assert {s["seed"] for s in starts}.isdisjoint(s["seed"] for s in shoot_starts(4, 50))


def test_summary_bins():
    stats = [{"difficulty": d, "success": d < 0.5, "time_to_goal_s": 1.0 if d < 0.5 else None,
              "out_of_field": d > 0.9, "jerk": 0.0} for d in np.linspace(0, 1, 50)]
    m = summarize_shots(stats)
    assert m["success_rate"] == pytest.approx(25 / 50)
    assert m["success_by_difficulty"]["0.0-0.2"] == 1.0 and m["success_hard_rate"] == 0.0
    assert m["out_of_field_rate"] == pytest.approx(sum(d > 0.9 for d in np.linspace(0, 1, 50)) / 50)


@pytest.mark.parametrize("kw, error, needle", [
    (dict(state_num=(9, 9)), TypeError, "state_num takes 4 values"),
    (dict(collect_ramp=1.5), ValueError, "collect_ramp"),
    (dict(collect_revisit=-0.1), ValueError, "collect_revisit"),
    (dict(interpolation="cubic"), ValueError, "interpolation"),
    (dict(task="kick"), ValueError, "task"),
])
def test_bad_settings(kw, error, needle):
    with pytest.raises(error, match=needle):
        check(Args.quick(task=kw.pop("task", "shoot"), **kw))


def test_task_defaults():
    chase, shoot = Args(), Args(task="shoot")
    assert chase.state_num == (9, 9) and chase.batch_camera == "render"
    assert len(shoot.state_num) == 4 and shoot.batch_camera == "analytic"
    assert Args.quick(task="shoot").collect_frames < shoot.collect_frames


def test_cli_bad_shoot_setting_is_one_line(tmp_path, capsys):
    code = cli.main(["reproduce", "--task", "shoot", "--out", str(tmp_path / "r"), "--set", "state_num=9,9"])
    err = capsys.readouterr().err
    assert code == 2 and "state_num" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()
    with pytest.raises(SystemExit):
        cli.main(["reproduce", "--task", "kick"])


@pytest.fixture(scope="module")
def quick_shoot(tmp_path_factory):
    out = tmp_path_factory.mktemp("shoot")
    metrics = run(Args.quick(task="shoot", out=str(out), progress=False, seed=100), quiet=True)
    return out, metrics


@pytest.mark.slow
def test_quick_shoot_run_writes_everything(quick_shoot):
    out, metrics = quick_shoot
    for name in ("metrics.json", "metrics.txt", "batch_runs.json", "dataset.npz", "agent_cvq.npz",
                 "agent_tabular.npz", "agent_cvq_annealed.npz", "shoot_success.png", "shoot_paths.png",
                 "shoot_strip.png"):
        assert (out / name).is_file(), name
    saved = json.loads((out / "metrics.json").read_text())
    for m in ("cvq", "tabular", "cvq_annealed", "random"):
        entry = saved[m]
        assert entry["starts"] == 20 and 0 <= entry["success_rate"] <= 1
        assert set(entry["success_by_difficulty"]) == {"0.0-0.2", "0.2-0.4", "0.4-0.6", "0.6-0.8", "0.8-1.0"}
        for key in ("success_hard_rate", "time_to_goal_s", "out_of_field_rate", "jerk"):
            assert key in entry
    assert saved["config"]["task"] == "shoot" and saved["dataset"]["ramp_frames"] > 0
    assert saved["provenance"]["command"].startswith("cvq reproduce --task shoot --seed 100 --quick")
    assert "step_response_s" not in saved["runtime_s"]


@pytest.mark.slow
def test_learned_policy_scores_more_than_random_from_easy_starts(quick_shoot):
    """From 20 easy starts (difficulty <= 0.2, seeds fixed), cvq scores more often than the random
    policy of the collection, both measured here."""
    from cvq.agent import Agent

    out, _ = quick_shoot
    agent = Agent.load(out / "agent_cvq.npz")
    rand = HeldRandom(np.asarray(agent.action_grid.vertices), hold=Args().timeout, seed=0)
    env = make_shoot_env("analytic")
    try:
        def goals(policy):
            return sum(run_shot(env, policy, seed=7_000 + k, difficulty=d, frames=600)["end"] == "goal"
                       for k, d in enumerate(np.linspace(0.0, 0.2, 20)))

        learned, random = goals(agent), goals(rand)
    finally:
        env.close()
    assert learned > random, (learned, random)


def test_results_page_has_the_shoot_study_table():
    from cvq.paper.results import study_section
    from cvq.paper.study.stats import aggregate_runs

    runs = [{"metrics": {"cvq": {"success_rate": 0.5 + 0.1 * k, "success_hard_rate": 0.1 * k,
                                 "out_of_field_rate": 0.2, "time_to_goal_s": 3.0, "jerk": 0.01, "sweeps": 10}}}
            for k in range(3)]
    study = {"study": {"seeds": [0, 1, 2], "set": {"task": "shoot"}}, "status": "complete",
             "groups": [{"label": "", "seeds": [0, 1, 2], "failed_seeds": [], "methods": aggregate_runs(runs)}]}
    text = "\n".join(study_section(study, "docs/shoot_study.json"))
    assert "The shoot task" in text and "success, difficulty 0.8-1" in text and "60% ± " in text
    assert "final error" not in text and "cvq study --seeds 0-2 --task shoot" in text
