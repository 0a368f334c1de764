"""`cvq study`: parsing and validation, statistics, the pool and Ray backends giving the same
results, per-run files, resume, failures, Ctrl-C and bad input (tiny runs: a few seconds each)."""
import importlib.util
import json
import math
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from cvq.paper import cli
from cvq.paper.experiment import METHODS
from cvq.paper.study import (STUDY_METRICS, RunSpec, Study, StudyError, aggregate_runs, format_markdown, format_table,
                             load_run, mean_interval, parse_seeds, parse_setting, parse_sweep, pool_results,
                             ray_results, run_study, t_quantile)
from cvq.persist import write_atomic

# A run of a few seconds: 3000 frames, 10 sweeps, 3 analytic starts of 40 frames.
TINY = ["collect_frames=3000", "max_sweeps=10", "batch_starts=3", "batch_camera=analytic", "eval_frames=40",
        "fig9_frames=20", "fig9_push_frame=10"]
TINY_CLI = [a for kv in TINY for a in ("--set", kv)]


def tiny(seeds="0-3", sweeps=(), figures=False, extra=()):
    return Study.parse(seeds, sets=TINY + list(extra), sweeps=sweeps, figures=figures)


def _cli(*args, env=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "cvq", "study", *args], capture_output=True, text=True,
                          timeout=timeout, env=env)


def _without_execution(result):
    return {k: v for k, v in result.items() if k != "execution"}


# ----------------------------------------------------------------------------------------
# parsing
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("text, seeds", [("0-19", list(range(20))), ("7", [7]), ("0,2,5", [0, 2, 5]),
                                         ("0-2,10-11", [0, 1, 2, 10, 11]), (" 3 , 1 ", [3, 1])])
def test_parse_seeds(text, seeds):
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize("text, needle", [("5-3", "runs backwards"), ("a-b", "neither a seed nor a range"),
                                          ("-1", "non-negative"), ("0-5,3", "seed 3 appears twice"),
                                          ("1,1", "appears twice"), ("", "neither"), ("0-", "neither"),
                                          ("3000000000", "2^31-1"), ("1.5", "neither")])
def test_parse_seeds_rejects(text, needle):
    with pytest.raises(StudyError, match=re.escape(needle)):
        parse_seeds(text)


@pytest.mark.parametrize("text, key, value", [
    ("alpha=0.1", "alpha", 0.1), ("collect_frames=400_000", "collect_frames", 400000),
    ("shuffle=true", "shuffle", True), ("shuffle=0", "shuffle", False),
    ("goal_tolerance=None", "goal_tolerance", None), ("goal_tolerance=8", "goal_tolerance", 8.0),
    ("eval_frames=100", "eval_frames", 100), ("state_num=11,11", "state_num", (11, 11)),
    ("state_num=(7, 9)", "state_num", (7, 9)), ("collect_distance=0.5,2", "collect_distance", (0.5, 2.0)),
    ("batch_camera=render", "batch_camera", "render"), ("explore=representative", "explore", "representative"),
])
def test_parse_setting_by_field_type(text, key, value):
    k, v = parse_setting(text)
    assert (k, v) == (key, value) and type(v) is type(value)


@pytest.mark.parametrize("text, needle", [
    ("alhpa=0.1", "unknown setting 'alhpa' (did you mean alpha?)"), ("bogus=1", "unknown setting"),
    ("alpha=abc", "alpha must be a number"), ("alpha=nan", "finite"), ("collect_frames=1.5", "must be an integer"),
    ("shuffle=maybe", "true or false"),
    ("state_num=9,x", "must be an integer"), ("batch_camera=fisheye", "must be one of"),
    ("eval_frames=many", "must be an integer"), ("seed=3", "set by the study (--seeds)"),
    ("out=/tmp/x", "set by the study"), ("workers=4", "set by the study"), ("figures=true", "--figures"),
    ("alpha", "KEY=VALUE"), ("=3", "KEY=VALUE"),
])
def test_parse_setting_rejects(text, needle):
    with pytest.raises(StudyError) as e:
        parse_setting(text)
    assert needle in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("sets, needle", [
    (["state_num=9"], "state_num takes 2 values"), (["state_num=9,9,9"], "state_num takes 2 values"),
    (["task=shoot", "state_num=9,9"], "state_num takes 4 values"),
])
def test_state_num_takes_the_tasks_axes(sets, needle):
    """A state grid's axes are the task's state's (checked with the task, before any run)."""
    with pytest.raises(StudyError) as e:
        Study.parse("0", sets=sets)
    assert needle in str(e.value) and "\n" not in str(e.value)


def test_parse_sweep():
    assert parse_sweep("alpha=0.1,0.2") == ("alpha", [0.1, 0.2])
    assert parse_sweep("state_num=(9,9),(11, 11)") == ("state_num", [(9, 9), (11, 11)])
    assert parse_sweep("goal_tolerance=None,5") == ("goal_tolerance", [None, 5.0])
    for text, needle in [("alpha=0.1,0.1", "appears twice"), ("state_num=9,9", "in parentheses"),
                         ("alpha=0.1,x", "must be a number"), ("seed=1,2", "set by the study")]:
        with pytest.raises(StudyError, match=needle):
            parse_sweep(text)


def test_study_groups_and_runs():
    s = Study.parse("3,1", sets=["alpha=0.1"], sweeps=["gamma=0.8,0.9", "state_num=(9,9),(11,11)"])
    labels = [label for label, _ in s.groups()]
    assert labels == ["gamma=0.8,state_num=9x9", "gamma=0.8,state_num=11x11",
                      "gamma=0.9,state_num=9x9", "gamma=0.9,state_num=11x11"]
    runs = s.runs()
    assert len(runs) == 8 and runs[0].id == "gamma=0.8,state_num=9x9/seed-3" and runs[1].seed == 1
    assert runs[-1].settings == {"alpha": 0.1, "gamma": 0.9, "state_num": (11, 11)}
    cfg = s.config(s.groups()[1][1])
    assert cfg["alpha"] == 0.1 and cfg["gamma"] == 0.8 and cfg["state_num"] == [11, 11]
    assert not set(cfg) & {"seed", "out", "workers", "progress", "figures"}
    assert Study.parse("0").runs()[0].id == "seed-0"
    quick = Study.parse("0", quick=True)
    assert quick.config({})["collect_frames"] == 120_000 and quick.config({})["batch_camera"] == "analytic"


def test_study_rejects_from_python():
    with pytest.raises(StudyError, match="both"):
        Study.parse("0", sets=["alpha=0.1"], sweeps=["alpha=0.2,0.3"])
    with pytest.raises(StudyError, match="set twice"):
        Study.parse("0", sets=["alpha=0.1", "alpha=0.2"])
    with pytest.raises(StudyError, match="alpha must be of type float"):
        Study([0], settings={"alpha": "0.1"})
    with pytest.raises(StudyError, match="takes 2 values"):
        Study([0], sweep={"state_num": [(9, 9), (9, 9, 9)]})
    with pytest.raises(StudyError, match="appears twice"):
        Study([0, 0])
    with pytest.raises(StudyError, match="no seeds"):
        Study([])
    with pytest.raises(StudyError, match="integers from 0"):
        Study([-1])


# ----------------------------------------------------------------------------------------
# statistics
# ----------------------------------------------------------------------------------------
def test_t_quantile_matches_the_table():
    # Student t 0.975 quantiles (any statistics table; scipy.stats.t.ppf(0.975, df))
    for df, q in [(1, 12.706204736), (2, 4.302652730), (3, 3.182446305), (9, 2.262157163),
                  (19, 2.093024054), (30, 2.042272456), (1000, 1.962339081)]:
        assert t_quantile(0.975, df) == pytest.approx(q, abs=1e-7)
    assert t_quantile(0.5, 7) == pytest.approx(0.0, abs=1e-12)
    assert t_quantile(0.025, 19) == pytest.approx(-2.093024054, abs=1e-7)
    with pytest.raises(ValueError):
        t_quantile(1.0, 3)


def test_mean_interval():
    s = mean_interval([1.0, 2.0, 3.0, 4.0])
    half = 3.182446305 * np.std([1, 2, 3, 4], ddof=1) / 2
    assert s["n"] == 4 and s["mean"] == 2.5 and s["min"] == 1.0 and s["max"] == 4.0
    assert s["std"] == pytest.approx(np.std([1, 2, 3, 4], ddof=1))
    assert s["ci95"] == pytest.approx([2.5 - half, 2.5 + half])
    clipped = mean_interval([0.0, 0.0, 0.1], (0.0, 1.0))
    assert clipped["ci95"][0] == 0.0 and 0.1 < clipped["ci95"][1] < 1.0
    one = mean_interval([0.3])
    assert one["std"] is None and one["ci95"] is None and one["mean"] == 0.3
    assert mean_interval([])["mean"] is None


def _fake_metrics(x):
    method = {"success_rate": x, "final_error_px": 10 * x if x > 0 else None, "jerk": x / 100,
              "ball_lost_rate": 1 - x, "time_to_goal_s": None, "sweeps": 3}
    return {"cvq": method, "tabular": dict(method, success_rate=x / 2), "cvq_annealed": dict(method),
            "dataset": {"size": 5}, "config": {"seed": 0}, "runtime_s": {"total_s": 1.0}}


def test_aggregate_every_method_the_metrics_hold():
    runs = [{"metrics": _fake_metrics(x)} for x in (0.0, 0.5, 1.0)]
    agg = aggregate_runs(runs)
    assert list(agg) == ["cvq", "tabular", "cvq_annealed"]
    assert set(agg["cvq"]) == set(STUDY_METRICS)
    assert agg["tabular"]["success_rate"]["mean"] == pytest.approx(0.25)
    assert agg["cvq"]["final_error_px"]["n"] == 2 and agg["cvq"]["final_error_px"]["values"] == [None, 5.0, 10.0]
    assert agg["cvq"]["time_to_goal_s"]["n"] == 0
    assert agg["cvq"]["ball_lost_rate"]["ci95"][1] <= 1.0


# ----------------------------------------------------------------------------------------
# files
# ----------------------------------------------------------------------------------------
def test_write_atomic_leaves_no_temporary(tmp_path):
    p = tmp_path / "a" / "x.json"
    write_atomic(p, b"first")
    write_atomic(p, b"second")
    assert p.read_bytes() == b"second" and [f.name for f in p.parent.iterdir()] == ["x.json"]


def test_load_run_trusts_only_whole_matching_files(tmp_path):
    spec = RunSpec(id="seed-4", group="", seed=4, quick=False, settings={}, figures=False)
    good = {"format": "cvq-study-run", "version": 1, "run": "seed-4", "group": "", "seed": 4,
            "config": {"alpha": 0.2}, "status": "ok", "metrics": _fake_metrics(0.5)}
    p = tmp_path / "seed-4.json"
    text = json.dumps(good)
    p.write_text(text)
    assert load_run(p, spec, {"alpha": 0.2}) == good
    assert load_run(p, spec, {"alpha": 0.3}) is None  # other settings
    for bad in (text[: len(text) // 2], "", "[]", "\x00\xff",
                json.dumps(dict(good, seed=5)), json.dumps(dict(good, status="failed")),
                json.dumps(dict(good, metrics={"dataset": {}})), json.dumps(dict(good, format="other"))):
        p.write_text(bad)
        assert load_run(p, spec, {"alpha": 0.2}) is None, bad[:40]
    assert load_run(tmp_path / "missing.json", spec, {}) is None


# ----------------------------------------------------------------------------------------
# whole studies (tiny runs)
# ----------------------------------------------------------------------------------------
# The tests that use pool_study or local_ray are in xdist group "study": one worker builds them.
@pytest.fixture(scope="module")
def pool_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("pool")
    result = run_study(tiny("0-3"), out, workers=2, progress=False)
    return out, result


@pytest.mark.slow  # whole study runs on a process pool
@pytest.mark.xdist_group("study")  # shares pool_study
def test_pool_study_files(pool_study):
    out, result = pool_study
    assert result == json.loads((out / "study.json").read_text())
    assert result["status"] == "complete" and result["failed"] == []
    assert sorted(p.name for p in (out / "runs").iterdir()) == [f"seed-{s}.json" for s in range(4)]
    assert (out / "study.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.rglob("fig*.png"))  # no --figures: the runs write none
    for s in range(4):
        run = json.loads((out / "runs" / f"seed-{s}.json").read_text())
        assert run["status"] == "ok" and run["seed"] == s and run["metrics"]["config"]["seed"] == s
        assert run["metrics"]["config"]["workers"] == 1 and run["metrics"]["config"]["figures"] is False
        assert run["metrics"]["figures"] == {}


@pytest.mark.slow  # whole study runs on a process pool
@pytest.mark.xdist_group("study")  # shares pool_study
def test_pool_study_aggregates_the_run_files(pool_study):
    out, result = pool_study
    runs = [json.loads((out / "runs" / f"seed-{s}.json").read_text())["metrics"] for s in range(4)]
    (group,) = result["groups"]
    assert group["seeds"] == [0, 1, 2, 3]
    for method in METHODS:
        for key in ("success_rate", "jerk", "ball_lost_rate", "sweeps"):
            vals = [r[method][key] for r in runs]
            st = group["methods"][method][key]
            assert st["values"] == vals
            assert st["mean"] == pytest.approx(np.mean(vals)) and st["std"] == pytest.approx(np.std(vals, ddof=1))
            assert st["min"] == min(vals) and st["max"] == max(vals)
            # the t interval from the table's quantile (df 3), clipped to the metric's range
            half = 3.182446305 * np.std(vals, ddof=1) / 2
            lo, hi = STUDY_METRICS[key]
            assert st["ci95"] == pytest.approx([max(lo, np.mean(vals) - half), min(hi, np.mean(vals) + half)])
    table = format_table(result)
    assert "cvq" in table and "tabular" in table and "95% CI (t)" in table
    md = format_markdown(result).splitlines()
    assert md[0] == "| metric (4 seeds) | " + " | ".join(METHODS) + " |" and len(md) == 2 + 4
    st = group["methods"]["cvq"]["jerk"]
    # header, rule, success, final error, jerk
    assert f"{st['mean']:.2e} [{st['ci95'][0]:.2e}, {st['ci95'][1]:.2e}]" in md[4]


@pytest.mark.slow  # whole study runs on a process pool
@pytest.mark.xdist_group("study")  # shares pool_study
def test_a_study_run_is_the_reproduce_run(pool_study, tmp_path):
    """The study calls experiment.run: its run file holds what `run` itself returns for the seed."""
    from cvq.paper.experiment import Args, run

    out, _ = pool_study
    stored = json.loads((out / "runs" / "seed-2.json").read_text())["metrics"]
    kw = dict(parse_setting(t) for t in TINY)
    direct = json.loads(json.dumps(run(Args(out=str(tmp_path), seed=2, workers=1, progress=False,
                                            figures=False, **kw), quiet=True)))
    for m in (stored, direct):
        m.pop("runtime_s")
        m["config"].pop("out")
    assert stored == direct


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    # address="local": a Ray of its own, even when a cluster (`ray start --head`) runs on this machine
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.mark.slow
@pytest.mark.xdist_group("study")
def test_ray_gives_the_same_study(pool_study, local_ray, tmp_path):
    out, result = pool_study
    ray_result = run_study(tiny("0-3"), tmp_path, ray=True, progress=False)
    assert ray_result["execution"]["backend"] == "ray" and result["execution"]["backend"] == "pool"
    assert _without_execution(ray_result) == _without_execution(result)
    for s in range(4):
        a = json.loads((out / "runs" / f"seed-{s}.json").read_text())
        b = json.loads((tmp_path / "runs" / f"seed-{s}.json").read_text())
        a["metrics"].pop("runtime_s"), b["metrics"].pop("runtime_s")
        assert a == b


def _crash_on_seed_1(job):
    if job["seed"] == 1:
        os._exit(3)  # a hard crash: no exception, no result
    return {"status": "ok", "metrics": {"seed": job["seed"]}}


def _specs(n):
    return [RunSpec(id=f"seed-{s}", group="", seed=s, quick=False, settings={}, figures=False) for s in range(n)]


def test_pool_crashed_worker_fails_its_run_only():
    """One worker: the runs after the crash go on in a new one."""
    got = {spec.seed: res for spec, res in pool_results(_specs(4), 1, target=_crash_on_seed_1)}
    assert [got[s]["status"] for s in range(4)] == ["ok", "failed", "ok", "ok"]
    assert got[3]["metrics"] == {"seed": 3} and "exit code 3" in got[1]["error"]


@pytest.mark.slow
@pytest.mark.xdist_group("study")
def test_ray_crashed_worker_fails_its_run_only(local_ray):
    from ray import cloudpickle  # Ray's own copy pickles its tasks

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # Ray's workers cannot import tests/
    try:
        got = {spec.seed: res for spec, res in ray_results(_specs(3), target=_crash_on_seed_1)}
    finally:
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert got[0]["status"] == "ok" and got[2]["status"] == "ok", got
    assert got[1]["status"] == "failed" and "Ray task failed" in got[1]["error"]


@pytest.mark.slow  # whole study runs on a process pool
def test_failed_runs_are_reported_and_the_others_go_on(tmp_path):
    """collect_frames=1 in one stream passes every check but collects no experience, which only
    the run can tell: that group fails with its error (one line on stderr), the other group runs,
    with its figures (--figures), and the CLI exits 1."""
    sets = [a for kv in TINY + ["collect_streams=1"] if not kv.startswith("collect_frames=") for a in ("--set", kv)]
    p = _cli("--seeds", "0", *sets, "--sweep", "collect_frames=3000,1", "--figures", "--out", str(tmp_path),
             "--no-progress")
    assert p.returncode == 1, p.stderr
    result = json.loads((tmp_path / "study.json").read_text())
    ok, bad = result["groups"]
    assert ok["label"] == "collect_frames=3000" and ok["seeds"] == [0] and ok["failed_seeds"] == []
    assert bad["label"] == "collect_frames=1" and bad["seeds"] == [] and bad["failed_seeds"] == [0]
    (failure,) = result["failed"]
    assert failure["run"] == "collect_frames=1/seed-0" and "gave no experience" in failure["error"]
    assert failure["error"].startswith("ValueError: ") and "Traceback" in failure["traceback"]
    assert f"cvq study: run collect_frames=1/seed-0 failed: {failure['error']}" in p.stderr.splitlines()
    assert not (tmp_path / "runs" / "collect_frames=1" / "seed-0.json").exists()
    figs = sorted(f.name for f in (tmp_path / "runs" / "collect_frames=3000" / "seed-0").iterdir())
    assert figs == ["fig5_centroids.png", "fig6_actions.png", "fig7_step_response.png",
                    "fig8_motor_commands.png", "fig9_chase.png"]
    assert "1 failed" in p.stdout and str(tmp_path.resolve() / "study.json") in p.stdout


@pytest.mark.slow  # whole study runs on a process pool
def test_a_study_that_finished_no_run_does_not_claim_its_folder(tmp_path, capsys):
    """Every run failed: the folder is free for the next study, with or without --resume."""
    sets = [kv for kv in TINY if not kv.startswith("collect_frames=")]
    failed = run_study(Study.parse("0", sets=sets + ["collect_frames=1", "collect_streams=1"]), tmp_path, workers=1, progress=False)
    assert failed["groups"][0]["seeds"] == [] and len(failed["failed"]) == 1
    code, cap = _main(capsys, "--seeds", "0", *TINY_CLI, "--out", str(tmp_path), "--no-progress")
    assert code == 0, cap.err
    assert json.loads((tmp_path / "study.json").read_text())["groups"][0]["seeds"] == [0]


# checked before the child study starts, which a skip from inside the test would leave running
needs_psutil = pytest.mark.skipif(importlib.util.find_spec("psutil") is None, reason="needs psutil")


def _children(pid):
    import psutil

    return psutil.Process(pid).children(recursive=True)


def _interrupt_after(proc, out, n_files, sig, deadline_s=240):
    t0 = time.monotonic()
    while len(list((out / "runs").glob("seed-*.json"))) < n_files:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < deadline_s
        time.sleep(0.1)
    kids = _children(proc.pid)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    return kids, err


def _start(args):
    # SIGINT is ignored in processes started in the background by a shell: give the child the default
    return subprocess.Popen([sys.executable, "-m", "cvq", "study", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


@pytest.mark.slow
@needs_psutil
# the Ray run beside the module's local Ray, as a serial run has them, never beside a second one
@pytest.mark.parametrize("backend", [pytest.param([], id="pool"),
                                     pytest.param(["--ray"], id="ray", marks=pytest.mark.xdist_group("study"))])
def test_ctrl_c_keeps_finished_runs_and_resume_redoes_only_the_rest(tmp_path, backend):
    if backend:
        pytest.importorskip("ray")
    args = ["--seeds", "0-4", *TINY_CLI, "--workers", "1", "--out", str(tmp_path), "--no-progress", *backend]
    proc = _start(args)
    kids, err = _interrupt_after(proc, tmp_path, 2, signal.SIGINT)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "--resume" in err and "Traceback" not in err
    time.sleep(1)
    assert not [k for k in kids if k.is_running() and k.status() != "zombie"], "workers left running"
    assert json.loads((tmp_path / "study.json").read_text())["status"] == "interrupted"
    kept = sorted(tmp_path.glob("runs/seed-*.json"))
    assert 2 <= len(kept) < 5 and not list(tmp_path.rglob("*.tmp"))
    for f in kept:
        assert json.loads(f.read_text())["status"] == "ok"
    kept[0].write_text(kept[0].read_text()[:100])  # a damaged file: redone, not trusted
    p = _cli(*(args[:-len(backend)] if backend else args), "--resume")  # resumed on the pool
    assert p.returncode == 0, p.stderr
    result = json.loads((tmp_path / "study.json").read_text())
    assert result["status"] == "complete" and result["execution"]["runs_resumed"] == len(kept) - 1
    assert result["groups"][0]["seeds"] == [0, 1, 2, 3, 4]
    assert json.loads(kept[0].read_text())["status"] == "ok"


# ----------------------------------------------------------------------------------------
# bad input: a one-line message, exit code 2, nothing written
# ----------------------------------------------------------------------------------------
def _main(capsys, *args):
    code = cli.main(["study", *args])
    return code, capsys.readouterr()


@pytest.mark.parametrize("args, needle", [
    (["--seeds", "5-3"], "runs backwards"), (["--seeds", "a-b"], "neither a seed nor a range"),
    (["--seeds", "-1"], "non-negative"), (["--seeds", "0-3,2"], "seed 2 appears twice"),
    (["--seeds", "0", "--set", "alhpa=0.1"], "unknown setting 'alhpa'"),
    (["--seeds", "0", "--set", "alpha=fast"], "alpha must be a number"),
    (["--seeds", "0", "--set", "collect_frames=1e9x"], "must be an integer"),
    (["--seeds", "0", "--sweep", "state_num=9,11"], "in parentheses"),
    (["--seeds", "0", "--set", "seed=2"], "--seeds"),
    (["--seeds", "0", "--ray", "127.0.0.1"], "HOST:PORT"),
    # checked by building what a run builds, not only by type: before anything runs
    (["--seeds", "0", "--set", "alpha=2"], "alpha: the learning rate must lie in (0, 1], got 2"),
    (["--seeds", "0", "--set", "gamma=1.5"], "gamma: the discount factor"),
    (["--seeds", "0", "--set", "collect_frames=0"], "collect_frames must be >= 1, got 0"),
    (["--seeds", "0", "--set", "state_num=1,9"], "state_num"),
    (["--seeds", "0", "--set", "timeout=0"], "timeout"),
    (["--seeds", "0", "--set", "hysteresis=-1"], "hysteresis"),
    (["--seeds", "0", "--set", "batch_starts=0"], "batch_starts must be >= 1"),
    (["--seeds", "0", "--set", "bearing_fraction=1.5"], "bearing_fraction must be in (0, 1]"),
    (["--seeds", "0", "--set", "step_distance=0.1"], "step_distance must be in [0.3, 20.0] m"),
    (["--seeds", "0", "--set", "collect_distance=0.1,3"], "collect_distance=(0.1, 3.0): start_distance_range"),
    (["--seeds", "0", "--set", "refine_threshold=-1"], "refine_threshold"),
    (["--seeds", "0", "--set", "refine_min_experiences=0"], "refine_min_experiences"),
    (["--seeds", "0", "--set", "fig9_push_frame=500"], "fig9_push_frame must be in [1, fig9_frames=240]"),
    (["--seeds", "0", "--sweep", "alpha=0.2,5"], "group alpha=5.0: alpha: the learning rate"),
])
def test_cli_bad_input(tmp_path, capsys, args, needle):
    out = tmp_path / "study"
    code, cap = _main(capsys, *args, "--out", str(out))
    assert code == 2
    assert needle in cap.err and cap.err.startswith("cvq study: error: ") and cap.err.count("\n") == 1, cap.err
    assert not out.exists() and cap.out == ""


def test_cli_unwritable_out(tmp_path, capsys):
    f = tmp_path / "a_file"
    f.write_text("x")
    for out in (f, f / "sub", Path("/proc/cvq-cannot-write-here")):
        code, cap = _main(capsys, "--seeds", "0", "--out", str(out))
        assert code == 2 and "--out" in cap.err and cap.err.count("\n") == 1, cap.err
    assert f.read_text() == "x"


@pytest.mark.slow  # whole study runs on a process pool
@pytest.mark.xdist_group("study")  # shares pool_study
def test_cli_refuses_a_folder_of_another_study(pool_study, tmp_path, capsys):
    src, _ = pool_study
    out = tmp_path / "copy"
    shutil.copytree(src, out)
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
    code, cap = _main(capsys, "--seeds", "0-3", *TINY_CLI, "--set", "alpha=0.1", "--out", str(out), "--resume")
    assert code == 2 and "other settings" in cap.err and "alpha" in cap.err and "0.1 here" in cap.err, cap.err
    code, cap = _main(capsys, "--seeds", "0-3", *TINY_CLI, "--quick", "--out", str(out), "--resume")
    assert code == 2 and "quick: false there, true here" in cap.err, cap.err
    code, cap = _main(capsys, "--seeds", "0-3", *TINY_CLI, "--out", str(out))  # no --resume
    assert code == 2 and "already holds a study" in cap.err and "--resume" in cap.err
    # study.json lost: the run files still tell their settings
    (out / "study.json").unlink()
    before.pop(out / "study.json")
    code, cap = _main(capsys, "--seeds", "0-3", *TINY_CLI, "--set", "alpha=0.1", "--out", str(out), "--resume")
    assert code == 2 and "seed-0.json was run with other settings" in cap.err, cap.err
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*")} == before


@pytest.mark.slow  # whole study runs on a process pool
@pytest.mark.xdist_group("study")  # shares pool_study
def test_cli_resume_of_a_finished_study_runs_nothing(pool_study, tmp_path, capsys):
    src, result = pool_study
    out = tmp_path / "copy"
    shutil.copytree(src, out)
    code, cap = _main(capsys, "--seeds", "0-3", *TINY_CLI, "--out", str(out), "--resume", "--no-progress")
    assert code == 0, cap.err
    again = json.loads((out / "study.json").read_text())
    assert again["execution"]["runs_resumed"] == 4 and _without_execution(again) == _without_execution(result)
    assert "4 runs (4 resumed)" in cap.out


def test_cli_ray_address_that_does_not_answer(tmp_path):
    out = tmp_path / "study"
    with socket.socket() as s:  # a closed port: refused at once
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    p = _cli("--seeds", "0", "--ray", f"127.0.0.1:{port}", "--out", str(out))
    assert p.returncode == 2 and "no Ray cluster answers there" in p.stderr, p.stderr
    # a port that accepts connections but never speaks: reported after --connect-timeout
    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen(8)
    try:
        p = _cli("--seeds", "0", "--ray", f"127.0.0.1:{silent.getsockname()[1]}", "--connect-timeout", "2",
                 "--out", str(out), timeout=60)
    finally:
        silent.close()
    assert p.returncode == 2 and "no Ray cluster answered within 2 s" in p.stderr, p.stderr
    assert p.stderr.strip().count("\n") <= 1 and "Traceback" not in p.stderr
    assert not out.exists() and time.monotonic() - t0 < 50


def test_cli_ray_not_installed(tmp_path):
    """Without Ray, --ray says how to install it (a stand-in `ray` package that fails to import)."""
    fake = tmp_path / "noray" / "ray"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('No module named ray')\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(fake.parent), os.environ.get("PYTHONPATH", "")]))
    out = tmp_path / "study"
    p = _cli("--seeds", "0", "--ray", "--out", str(out), env=env)
    assert p.returncode == 2 and "pip install 'cvq[ray]'" in p.stderr, p.stderr
    assert not out.exists()


@pytest.mark.slow
@needs_psutil
def test_sigterm_stops_the_workers_too(tmp_path):
    """A batch system's SIGTERM is a Ctrl-C: the workers are stopped, the finished runs kept."""
    proc = _start(["--seeds", "0-4", *TINY_CLI, "--workers", "2", "--out", str(tmp_path), "--no-progress"])
    kids, err = _interrupt_after(proc, tmp_path, 1, signal.SIGTERM)
    assert proc.returncode == 130 and "interrupted" in err, err
    time.sleep(1)
    assert kids and not [k for k in kids if k.is_running() and k.status() != "zombie"], "workers left running"
    assert json.loads((tmp_path / "study.json").read_text())["status"] == "interrupted"


# ----------------------------------------------------------------------------------------
# limits and folders: refused before anything, stop messages that name what exists
# ----------------------------------------------------------------------------------------
def test_a_seed_range_beyond_the_maximum_is_refused_before_any_list_is_made():
    import tracemalloc

    from cvq.paper.study.settings import MAX_STUDY_SEEDS

    assert len(parse_seeds(f"0-{MAX_STUDY_SEEDS - 1}")) == MAX_STUDY_SEEDS
    tracemalloc.start()
    try:
        t0 = time.perf_counter()
        for text in ("0-100000000", f"0-{MAX_STUDY_SEEDS}", f"5,10-{MAX_STUDY_SEEDS + 9}"):
            with pytest.raises(StudyError, match=rf"seeds; a study takes at most {MAX_STUDY_SEEDS}"):
                parse_seeds(text)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 1_000_000 and time.perf_counter() - t0 < 1.0  # no list of the seeds was made
    with pytest.raises(StudyError, match="at most"):
        Study(list(range(MAX_STUDY_SEEDS + 1)))


def test_cli_study_refuses_a_huge_seed_range_at_once(tmp_path, capsys):
    out = tmp_path / "s"
    code, cap = _main(capsys, "--seeds", "0-100000000", "--quick", "--out", str(out))
    assert code == 2 and "100000001 seeds; a study takes at most" in cap.err and not out.exists()


@pytest.mark.parametrize("finished", [0, 2])
def test_an_interrupted_study_names_only_folders_that_exist(tmp_path, capsys, monkeypatch, finished):
    from cvq.paper import study as st
    from cvq.paper.study.store import RUN_FORMAT

    out = tmp_path / "s"

    def stopped(spec, out_, **kw):
        for s in range(finished):  # runs that finished before Ctrl-C
            write_atomic(Path(out_) / "runs" / f"seed-{s}.json",
                         json.dumps({"format": RUN_FORMAT, "status": "ok"}).encode())
        raise KeyboardInterrupt

    monkeypatch.setattr(st, "run_study", stopped)
    code, cap = _main(capsys, "--seeds", "0-3", *TINY_CLI, "--out", str(out))
    assert code == 130
    if finished:
        assert f"the 2 finished runs are kept in {out / 'runs'}" in cap.err and (out / "runs").is_dir()
    else:
        assert "no run had finished" in cap.err and "runs" not in cap.err


def test_a_study_refuses_a_folder_of_a_reproduce_run(tmp_path, capsys):
    (tmp_path / "metrics.json").write_text("{}")
    code, cap = _main(capsys, "--seeds", "0", *TINY_CLI, "--out", str(tmp_path))
    assert code == 2 and "holds the files of a `cvq reproduce` run (metrics.json" in cap.err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json"]
