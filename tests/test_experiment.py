"""The reproduction: `cvq reproduce --quick` outputs, determinism, the notebook, CLI errors."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cvq.paper.experiment import METHODS

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ["fig5_centroids.png", "fig6_actions.png", "fig7_step_response.png",
           "fig8_motor_commands.png", "fig9_chase.png"]
METHOD_KEYS = {"success_rate", "time_to_goal_s", "final_error_px", "jerk", "ball_lost_rate", "settling_rate", "sweeps"}


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "cvq", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=300)


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick")
    p = _cli("reproduce", "--quick", "--out", str(out), "--seed", "0", "--no-progress")
    assert p.returncode == 0, p.stdout + p.stderr
    return out, p


@pytest.mark.slow
@pytest.mark.xdist_group("quick_run")  # one worker runs it
def test_quick_reproduce_writes_everything(quick_run):
    out, p = quick_run
    for name in FIGURES + ["metrics.json", "metrics.txt", "dataset.npz"] + [f"agent_{m}.npz" for m in METHODS]:
        f = out / name
        assert f.is_file() and f.stat().st_size > 0, name
    for name in FIGURES:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert str(out.resolve()) in p.stdout
    assert "success_rate" in p.stdout  # the printed table


@pytest.mark.slow
@pytest.mark.xdist_group("quick_run")  # one worker runs it
def test_quick_metrics_schema(quick_run):
    out, _ = quick_run
    m = json.loads((out / "metrics.json").read_text())
    runs = json.loads((out / "batch_runs.json").read_text())
    for method in METHODS:
        assert METHOD_KEYS <= set(m[method]), set(m[method])
        # the rates are the per-start records of batch_runs.json, counted
        per_start = runs[method]
        assert m[method]["starts"] == len(per_start) == len(runs["starts"]) == 50
        assert m[method]["success_rate"] == sum(r["success"] for r in per_start) / 50
        assert m[method]["ball_lost_rate"] == sum(r["ball_lost"] for r in per_start) / 50
        assert m[method]["jerk"] == pytest.approx(np.mean([r["jerk"] for r in per_start]))
        assert m[method]["sweeps"] >= 1
    assert m["dataset"]["size"] > 0
    from cvq.data import Dataset
    d = Dataset.load(out / "dataset.npz")
    assert len(d) == m["dataset"]["size"]


@pytest.mark.slow
@pytest.mark.xdist_group("quick_run")  # one worker runs it
def test_quick_run_learns(quick_run):
    """Fails if learning breaks (quick settings, seed 0, the default seed): the paper's claim,
    cvq against tabular on the same data, and the jerk target (a tenth of tabular's) for cvq_annealed."""
    m = json.loads((quick_run[0] / "metrics.json").read_text())
    cvq_, tab, ref = m["cvq"], m["tabular"], m["cvq_annealed"]
    assert cvq_["ball_lost_rate"] < tab["ball_lost_rate"], (cvq_, tab)
    assert cvq_["jerk"] <= tab["jerk"] / 10, (cvq_["jerk"], tab["jerk"])
    assert ref["jerk"] <= tab["jerk"] / 10 and ref["ball_lost_rate"] < tab["ball_lost_rate"], (ref, tab)
    # the frozen defaults: no refinement round, then the annealed replay (3 halvings of
    # alpha, 10 sweeps each, 20 at alpha / 8) of cvq's learner on the same data, its experiences
    # inside the goal disc replayed from the goal (goal_attribution): a fit of its own
    assert ref["refine"]["vertices"] == 81 and ref["refine"]["rounds"] == []
    alpha = m["config"]["alpha"]
    assert m["config"]["goal_attribution"] == 1.0 and m["config"]["goal_box"] is None
    assert ref["anneal"] == {**ref["anneal"], "sweeps": 50, "alpha_first": alpha, "alpha_last": alpha / 8}
    assert ref["sweeps"] == sum(ref["refine"]["sweeps"]) + 50


@pytest.mark.slow
@pytest.mark.xdist_group("quick_run")  # one worker runs it
def test_quick_run_refined_settles_on_the_goal(quick_run):
    """Issue 15's per-seed targets on the quick seed-0 run: success >= 90 %, final error <= 8 px,
    ball lost <= 1 %, and settling (reach the goal, then stay within its tolerance) >= 95 %."""
    ref = json.loads((quick_run[0] / "metrics.json").read_text())["cvq_annealed"]
    assert ref["success_rate"] >= 0.9 and ref["settling_rate"] >= 0.95, ref
    assert ref["final_error_px"] <= 8.0 and ref["ball_lost_rate"] <= 0.01, ref


@pytest.mark.slow  # test_study's test_a_study_run_is_the_reproduce_run also runs a seed twice
def test_same_seed_same_metrics(tmp_path):
    from cvq.paper.experiment import Args, run

    kw = dict(collect_frames=3000, max_sweeps=10, batch_starts=4, batch_camera="analytic",
              eval_frames=60, fig9_frames=20, fig9_push_frame=10, workers=1, progress=False)
    m1 = run(Args(out=str(tmp_path / "a"), seed=3, **kw), quiet=True)
    m2 = run(Args(out=str(tmp_path / "b"), seed=3, **kw), quiet=True)
    for m in (m1, m2):
        m.pop("runtime_s")
        m["config"].pop("out")
    assert m1 == m2


@pytest.mark.slow  # two collections of the pipeline's goal modes
@pytest.mark.parametrize("mode", ["terminal", "continue"])
def test_collect_goal_modes(mode):
    """collect_goal only changes what the goal does during collection: terminal (a terminal
    experience with the goal reward) or continue (rewarded experiences that bootstrap)."""
    from cvq.data import collect
    from cvq.envs.collection import BallChaseCollection
    from cvq.paper.experiment import TASK_FLAGS, Args, make_agent, make_env, task_stats

    args = Args(collect_goal=mode)
    env = make_env("analytic", None)
    grid = make_agent(env, "cvq", args).state_grid
    plain = BallChaseCollection(explore="uniform", terminate_on_goal=(mode == "terminal"), goal_starts=0.0)
    d = collect(env, 20_000, seed=0, state_grid=grid, progress=False, info_flags=TASK_FLAGS, collection=plain)
    assert env.unwrapped.terminate_on_goal and env.unwrapped.start_distance_range == (0.8, 3.0)  # restored
    env.close()
    stats = task_stats(d.meta)
    rewarded = d.r > 0
    assert rewarded.any() and stats["goal_frames"] > 0
    if mode == "terminal":
        assert d.terminal[rewarded].all() and (d.r[rewarded] == 1.0).all()
        assert stats["episodes_goal"] == stats["episodes_visiting_goal"] > 0
    else:
        # (an interval that passes the goal and then loses the ball is terminal and rewarded)
        assert (~d.terminal[rewarded]).sum() > d.terminal[rewarded].sum()
        assert stats["episodes_goal"] == 0 and stats["episodes_visiting_goal"] > 0
        assert d.r.max() > 1.0  # 1 per goal frame, summed over the interval
        assert d.r.sum() <= stats["goal_frames"]  # the open interval at the end is dropped
        # the goal vertex now has experiences that start there
        from cvq.envs import GOAL
        i = int(grid.nearest(GOAL))
        assert any(int(grid.nearest(x)) == i for x in d.x[rewarded])


@pytest.mark.slow  # collects 20,000 frames
def test_collect_explore_representative():
    """explore="representative" draws each interval's action uniformly among the action grid's
    vertices (exact (0, 0) included), seeded; "uniform" keeps continuous torques."""
    from cvq.data import collect
    from cvq.paper.experiment import Args, make_agent, make_env

    args = Args()
    env = make_env("analytic", None, start_distance_range=tuple(args.collect_distance))
    probe = make_agent(env, "cvq", args)
    kw = dict(seed=0, state_grid=probe.state_grid, progress=False)
    d = collect(env, 5_000, explore="representative", action_grid=probe.action_grid, **kw)
    d2 = collect(env, 5_000, explore="representative", action_grid=probe.action_grid, **kw)
    u = collect(env, 2_000, explore="uniform", **kw)
    with pytest.raises(ValueError, match="action_grid"):
        collect(env, 10, explore="representative", **kw)
    with pytest.raises(ValueError, match="explore"):
        collect(env, 10, explore="greedy", **kw)
    env.close()
    verts = np.asarray(probe.action_grid.vertices)
    assert verts.shape == (25, 2)
    # every action is exactly one of the 25 vertices, and several distinct ones occur, (0, 0) too
    match = np.all(d.u[:, None, :] == verts[None, :, :], axis=2)
    assert match.any(axis=1).all()
    assert len(np.unique(match.argmax(axis=1))) >= 15
    assert np.all(d.u == 0.0, axis=1).any()
    assert d.meta["explore"] == "representative" and u.meta["explore"] == "uniform"
    np.testing.assert_array_equal(d.u, d2.u)
    # uniform: continuous torques, (almost surely) none on a vertex
    assert not np.all(u.u[:, None, :] == verts[None, :, :], axis=2).any()


@pytest.mark.slow  # 40,000 frames; its two halves are test_collect_explore_representative's
def test_collect_explore_mixture():
    """explore="mixture": about half the intervals hold a representative action (exact vertices,
    (0, 0) among them), the others a continuous torque; seeded."""
    from cvq.data import collect
    from cvq.paper.experiment import Args, make_agent, make_env

    args = Args()
    env = make_env("analytic", None, start_distance_range=tuple(args.collect_distance))
    probe = make_agent(env, "cvq", args)
    kw = dict(seed=0, state_grid=probe.state_grid, action_grid=probe.action_grid)
    d = collect(env, 20_000, explore="mixture", **kw)
    d2 = collect(env, 20_000, explore="mixture", **kw)
    with pytest.raises(ValueError, match="action_grid"):
        collect(env, 10, explore="mixture", seed=0, state_grid=probe.state_grid)
    env.close()
    verts = np.asarray(probe.action_grid.vertices)
    on_vertex = np.all(d.u[:, None, :] == verts[None, :, :], axis=2).any(axis=1)
    assert 0.4 < on_vertex.mean() < 0.6, on_vertex.mean()
    assert np.all(d.u == 0.0, axis=1).any()
    np.testing.assert_array_equal(d.u, d2.u)
    assert d.meta["explore"] == "mixture"


@pytest.mark.parametrize("kw, error, needle", [
    (dict(explore="greedy"), ValueError, "explore must be one of uniform, representative"),
    (dict(collect_goal="stop"), ValueError, "collect_goal must be one of terminal, continue"),
    (dict(collect_camera="fisheye"), ValueError, "collect_camera must be one of render, analytic"),
    (dict(alpha="0.1"), TypeError, "alpha must be of type float"),
    (dict(alpha=2.0), ValueError, "alpha: the learning rate"),
    (dict(gamma=1.0), ValueError, "gamma: the discount factor"),
    (dict(state_num=(9, 9, 9)), TypeError, "state_num takes 2 values"),
    (dict(action_num=(1, 5)), ValueError, "action_num"),
    (dict(timeout=0), ValueError, "timeout must be >= 1"),
    (dict(collect_frames=0), ValueError, "collect_frames must be >= 1"),
    (dict(eval_frames=0), ValueError, "eval_frames must be >= 1"),
    (dict(max_sweeps=0), ValueError, "max_sweeps must be >= 1"),
    (dict(refine_rounds=-1), ValueError, "refine_rounds must be >= 0"),
    (dict(refine_threshold=float("nan")), ValueError, "refine_threshold must be a finite number"),
    (dict(refine_threshold=-0.5), ValueError, "refine_threshold: must be a finite action distance"),
    (dict(goal_box=0.0), ValueError, "goal_box must be > 0"),
    (dict(goal_box=float("nan")), ValueError, "goal_box must be a finite number"),
    (dict(goal_box=20.0), ValueError, "goal_box=20.0: half_width: the box"),
    (dict(goal_attribution=0.0), ValueError, "goal_attribution must be > 0"),
    (dict(goal_attribution="1"), TypeError, "goal_attribution must be of type float"),
    (dict(bearing_fraction=0.0), ValueError, "bearing_fraction must be in (0, 1]"),
    (dict(goal_tolerance=0.0), ValueError, "goal_tolerance must be > 0"),
    (dict(collect_distance=(3.0, 1.0)), ValueError, "collect_distance=(3.0, 1.0)"),
    (dict(fig9_distance=0.2), ValueError, "fig9_distance must be in [0.3, 20.0] m"),
    (dict(fig9_push_speed=100.0), ValueError, "fig9_push_speed must be at most"),
    (dict(seed=-1), ValueError, "seed must be an integer from 0"),
])
def test_every_setting_checked_before_anything_is_written(tmp_path, kw, error, needle):
    from cvq.paper.experiment import Args, check, run

    out = tmp_path / "never"
    args = Args(out=str(out), progress=False, **kw)
    with pytest.raises(error) as e:
        check(args)
    assert needle in str(e.value) and "\n" not in str(e.value), str(e.value)
    with pytest.raises(error):
        run(args, quiet=True)
    assert not out.exists()
    check(Args())
    check(Args.quick())


def test_stages_say_which_stage_comes_first(tmp_path):
    from cvq.paper.experiment import Args, Run, step_responses, write_metrics

    run = Run.start(Args(out=str(tmp_path)), quiet=True)
    with pytest.raises(RuntimeError, match="no setup, agents yet: call collect_data, train_agents first"):
        step_responses(run)
    with pytest.raises(RuntimeError, match="call collect_data, train_agents, step_responses, batch_runs first"):
        write_metrics(run)


NOTEBOOK = ROOT / "notebooks" / "tutorial.ipynb"


def _images(nb) -> int:
    return sum(1 for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
               if "image/png" in o.get("data", {}))


def test_committed_notebook_shows_its_figures():
    """A reader on GitHub sees the tutorial executed: every figure, no error, no stale cell."""
    nbformat = pytest.importorskip("nbformat")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert _images(nb) >= 5
    assert all(c.get("execution_count") for c in code), "every code cell was executed"
    assert [c["execution_count"] for c in code] == list(range(1, len(code) + 1)), "in order, once"
    assert not [o for c in code for o in c.get("outputs", []) if o.get("output_type") == "error"]


@pytest.mark.slow
def test_notebook_runs(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    for c in nb.cells:
        if c.cell_type == "code":
            c.outputs = []
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    assert _images(nb) >= 5
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors
    assert list(tmp_path.iterdir()) == []  # the tutorial writes nothing where it runs


@pytest.mark.parametrize("args, needle", [
    (["reproduce", "--seed", "abc"], "--seed"),
    (["reproduce", "--seed", "-1"], "--seed"),
    (["reproduce", "--bogus"], "unrecognized arguments"),
    (["frobnicate"], "invalid choice"),
    (["reproduce", "--workers", "0"], "--workers"),
])
def test_cli_bad_arguments(args, needle):
    p = _cli(*args)
    assert p.returncode == 2
    assert needle in p.stderr
    assert "Traceback" not in p.stderr + p.stdout


@pytest.mark.parametrize("setting, needle", [
    ("collect_goal=stop", "collect_goal must be one of terminal, continue, got 'stop'"),
    ("explore=greedy", "explore must be one of uniform, representative"),
    ("alpha=2", "alpha: the learning rate must lie in (0, 1], got 2"),
    ("gamma=1.5", "gamma: the discount factor"),
    ("collect_frames=0", "collect_frames must be >= 1, got 0"),
    ("alhpa=0.1", "unknown setting 'alhpa' (did you mean alpha?)"),
    ("seed=3", "seed is set by cvq reproduce (--seed)"),
    ("workers=3", "(--workers)"),
    ("alpha", "expected KEY=VALUE"),
])
def test_cli_bad_setting_is_one_line_and_writes_nothing(tmp_path, setting, needle):
    out = tmp_path / "out"
    p = _cli("reproduce", "--quick", "--set", setting, "--out", str(out))
    assert p.returncode == 2, p.stderr
    assert p.stderr.startswith("cvq reproduce: error: ") and p.stderr.count("\n") == 1, p.stderr
    assert needle in p.stderr and p.stdout == ""
    assert not out.exists()


def test_cli_set_reaches_the_run(tmp_path):
    """--set gives the run its settings, on top of --quick (a tiny run: a few seconds)."""
    out = tmp_path / "out"
    tiny = ["collect_frames=3000", "max_sweeps=10", "batch_starts=3", "eval_frames=40", "fig9_frames=20",
            "fig9_push_frame=10", "collect_goal=continue", "explore=representative", "figures=false"]
    p = _cli("reproduce", "--quick", "--no-progress", "--workers", "1", "--out", str(out),
             *[a for kv in tiny for a in ("--set", kv)])
    assert p.returncode == 0, p.stderr
    cfg = json.loads((out / "metrics.json").read_text())["config"]
    assert (cfg["collect_goal"], cfg["explore"], cfg["collect_frames"], cfg["batch_starts"]) == \
        ("continue", "representative", 3000, 3)
    assert cfg["batch_camera"] == "analytic" and cfg["workers"] == 1 and cfg["figures"] is False


def test_cli_version():
    import cvq

    p = _cli("--version")
    assert p.returncode == 0 and p.stdout.strip() == f"cvq {cvq.__version__}"


def test_the_version_is_in_one_place():
    """cvq.__version__, the installed package's metadata, Cargo.toml (the one source) and the
    CHANGELOG's latest release all say the same version."""
    import importlib.metadata
    import re

    import cvq

    root = Path(__file__).resolve().parent.parent
    cargo = re.search(r'^version = "([^"]+)"', (root / "Cargo.toml").read_text(), re.M).group(1)
    release = re.search(r"^## (\S+)", (root / "CHANGELOG.md").read_text(), re.M).group(1)
    assert cvq.__version__ == importlib.metadata.version("cvq") == cargo == release
    pyproject = (root / "pyproject.toml").read_text()
    assert 'dynamic = ["version"]' in pyproject and not re.search(r"^version\s*=", pyproject, re.M)


def test_cli_unwritable_out(tmp_path):
    f = tmp_path / "a_file"
    f.write_text("x")
    for out in (str(f), str(f / "sub"), "/proc/cvq-cannot-write-here"):
        p = _cli("reproduce", "--quick", "--out", out)
        assert p.returncode == 2, (out, p.stderr)
        assert "--out" in p.stderr and "Traceback" not in p.stderr, p.stderr


def test_cli_no_command_prints_help():
    p = _cli()
    assert p.returncode == 2
    assert "reproduce" in p.stderr


# -- one run, one folder -------------------------------------------------------------------------
def _fake_stages(monkeypatch, tag: str, stop_after: int = 0, figures: bool = True):
    """Stand-in stages that write files named as the real ones (each holding ``tag``); with
    ``stop_after`` = k, Ctrl-C arrives as stage k + 1 begins."""
    from cvq.paper import experiment

    def writer(k, *names):
        def stage(run):
            if stop_after and k > stop_after:
                raise KeyboardInterrupt
            for name in names:
                (run.out / name).write_text(tag)
            if k == 2:
                run.agents = {"cvq": None}
        return stage

    monkeypatch.setattr(experiment, "collect_data", writer(1, "dataset.npz"))
    monkeypatch.setattr(experiment, "train_agents", writer(2, "agent_cvq.npz", "agent_tabular.npz"))
    monkeypatch.setattr(experiment, "step_responses", writer(3))
    monkeypatch.setattr(experiment, "batch_runs", writer(4))
    monkeypatch.setattr(experiment, "make_figures", writer(5, "fig5_centroids.png", "fig9_chase.png"))
    monkeypatch.setattr(experiment, "write_metrics", lambda run: writer(6, "metrics.json", "metrics.txt")(run) or {})
    from cvq.paper.experiment import Args
    return Args.quick(progress=False, figures=figures)


def _contents(folder: Path):
    return {p.name: p.read_text() for p in sorted(folder.iterdir())}


def test_a_run_moves_its_files_in_once_finished_and_never_mixes_two(tmp_path, monkeypatch):
    from dataclasses import replace

    from cvq.paper.experiment import run
    from cvq.paper.run_folder import RunFolderError, RunStopped

    out = tmp_path / "D"
    args = replace(_fake_stages(monkeypatch, "seed 0"), out=str(out))
    run(args, quiet=True)
    first = _contents(out)
    assert set(first) == {"dataset.npz", "agent_cvq.npz", "agent_tabular.npz", "fig5_centroids.png",
                          "fig9_chase.png", "metrics.json", "metrics.txt"} and set(first.values()) == {"seed 0"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["D"]  # no staging folder left
    (out / "notes.txt").write_text("mine")  # not a run's file: never touched
    # another run into D: refused before anything is written
    with pytest.raises(RunFolderError, match=r"--out .*D: holds the files of another run .*--overwrite"):
        run(replace(_fake_stages(monkeypatch, "seed 1"), out=str(out)), quiet=True)
    # with --overwrite, Ctrl-C after stage 3: D is as it was, the finished stages kept beside it
    with pytest.raises(RunStopped) as stopped:
        run(replace(_fake_stages(monkeypatch, "seed 1", stop_after=3), out=str(out)), quiet=True, overwrite=True)
    assert _contents(out) == {**first, "notes.txt": "mine"}
    partial = stopped.value.partial
    assert partial.parent == tmp_path and set(_contents(partial)) == {"dataset.npz", "agent_cvq.npz", "agent_tabular.npz"}
    # a finished run with --overwrite and without figures: only its own files, the old figures gone
    run(replace(_fake_stages(monkeypatch, "seed 1", figures=False), out=str(out)), quiet=True, overwrite=True)
    now = _contents(out)
    assert now.pop("notes.txt") == "mine" and set(now.values()) == {"seed 1"}
    assert set(now) == {"dataset.npz", "agent_cvq.npz", "agent_tabular.npz", "metrics.json", "metrics.txt"}


def test_a_failed_run_leaves_no_staging_folder(tmp_path, monkeypatch):
    from dataclasses import replace

    from cvq.paper import experiment

    args = replace(_fake_stages(monkeypatch, "x"), out=str(tmp_path / "D"))
    monkeypatch.setattr(experiment, "batch_runs", lambda run: (_ for _ in ()).throw(OSError("disk full")))
    with pytest.raises(OSError, match="disk full"):
        experiment.run(args, quiet=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # D never made, no staging left


@pytest.mark.parametrize("argv, needle", [
    (["reproduce", "--quick", "--out", ""], "--out: the folder name is empty"),
    (["reproduce", "--quick", "--out", "  "], "--out: the folder name is empty"),
    (["study", "--seeds", "0", "--quick", "--out", ""], "--out: the folder name is empty"),
])
def test_cli_refuses_an_empty_out(argv, needle, tmp_path, monkeypatch, capsys):
    from cvq.paper import cli

    monkeypatch.chdir(tmp_path)
    try:
        code = cli.main(argv)
    except SystemExit as e:  # argparse's error, as for every bad option of cvq reproduce
        code = e.code
    assert code == 2
    assert needle in capsys.readouterr().err
    assert not list(tmp_path.iterdir())  # nothing written in the working folder


def test_cli_reproduce_refuses_a_folder_of_another_run_and_names_the_flag(tmp_path, capsys):
    from cvq.paper import cli

    (tmp_path / "metrics.json").write_text("{}")
    with pytest.raises(SystemExit) as e:
        cli.main(["reproduce", "--quick", "--out", str(tmp_path)])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "holds the files of another run (metrics.json)" in err and "--overwrite" in err
    assert _contents(tmp_path) == {"metrics.json": "{}"}
