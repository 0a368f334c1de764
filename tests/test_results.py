"""docs/results.md generated from small JSON files this test writes; provenance; old method names."""
import json
import math

import pytest

from cvq.paper import results
from cvq.paper.args import Args
from cvq.paper.metrics import renamed_methods
from cvq.paper.provenance import provenance, reproduce_command, seed_ranges, study_command
from cvq.paper.study.stats import t_quantile

PROV = {"command": "cvq study --seeds 0-2", "commit": "0123456789abcdef", "dirty": False,
        "versions": {"cvq": "9.9.9", "numpy": "1.0", "gymnasium": "2.0", "pybullet": None, "python": "3.11"},
        "machine": {"platform": "TestOS-1", "architecture": "x86_64", "cpus": 7}}


def _method(**values):
    return {"success_rate": 1.0, "settling_rate": 1.0, "ball_lost_rate": 0.0, "time_to_goal_s": 3.0,
            "final_error_px": 1.5, "jerk": 1e-4, "sweeps": 40, "starts": 50, **values}


def _stats(values):
    return {"n": len(values), "values": values}


def test_results_md_from_small_json(tmp_path):
    metrics = {"cvq": _method(), "tabular": _method(success_rate=0.5), "cvq_refined": _method(final_error_px=0.25),
               "dataset": {"size": 10},
               "config": {"seed": 4, "batch_camera": "analytic", "alpha": 0.1, "eval_frames": 400}}
    study = {"status": "complete", "provenance": PROV,
             "study": {"seeds": [0, 1, 2], "quick": True, "set": {}, "sweep": {}, "figures": False},
             "groups": [{"label": "", "seeds": [0, 1, 2], "failed_seeds": [],
                         "methods": {"cvq": {"success_rate": _stats([1.0, 0.5, 0.0]),
                                             "final_error_px": _stats([1.0, 2.0, 3.0]),
                                             "jerk": _stats([None, 1e-3, 3e-3])}}}]}
    bench = {"bench": "bench/peers.py", "provenance": PROV, "records": [
        {"task": "Pendulum-v1", "method": "cvq", "frames": 25_000, "seed": s, "experience_s": 1.0,
         "learning_s": 2.0 + s, "metrics": {"mean_return": -700.0 - 10 * s, "episodes": 20, "returns": [1.0]}}
        for s in range(3)]}
    for name, obj in (("metrics.json", metrics), ("study.json", study), ("peers.json", bench)):
        (tmp_path / name).write_text(json.dumps(obj))
    out = tmp_path / "docs" / "results.md"
    assert results.main(["--metrics", str(tmp_path / "metrics.json"), "--study", str(tmp_path / "study.json"),
                         "--bench", str(tmp_path / "peers.json"), "--out", str(out)]) == 0
    text = out.read_text()
    # the one seed: the old key comes back under its current name, each value as the run has it
    assert "| cvq_annealed | 100% | 100% | 0% | 3.00 | 0.25 |" in text and "cvq_refined" not in text
    assert "- provenance: not recorded" in text
    # rebuilt from its config; eval_frames at the env's time limit is the default, left out
    assert "`cvq reproduce --seed 4 --quick --set alpha=0.1`" in text
    # the study: mean ± t(0.975, 2) s / sqrt(3), a rate in percentage points, the missing jerk skipped
    half = t_quantile(0.975, 2) * 1.0 / math.sqrt(3)  # the standard deviation of 1, 2, 3 is 1
    assert f"50% ± {half / 2 * 100:.0f} pp (n=3)" in text  # that of 1, 0.5, 0 is 0.5
    assert f"2.00 ± {half:.2f} (n=3)" in text
    assert "2.00e-03 ± " in text and "(n=2)" in text
    assert "- command: `cvq study --seeds 0-2`" in text and "`0123456789ab`" in text
    assert "cvq 9.9.9, numpy 1.0, gymnasium 2.0, python 3.11" in text and "TestOS-1, 7 CPUs" in text
    # the bench: one row per method and budget, means over the three seeds
    assert "### Pendulum-v1" in text and "| cvq | 25,000 | -710 ± " in text
    assert "| method | frames | mean_return | experience + learning s |" in text  # numbers only, no counts
    assert "## Not generated" not in text


def test_results_md_names_what_is_missing(tmp_path):
    text = results.render(metrics=tmp_path / "metrics.json", studies=[tmp_path / "study.json"], benches=[])
    assert "## Not generated" in text and f"`{tmp_path / 'study.json'}`" in text
    assert "|" not in text  # no table without an input


def test_results_refuses_a_damaged_file(tmp_path, capsys):
    (tmp_path / "metrics.json").write_text("{half")
    assert results.main(["--metrics", str(tmp_path / "metrics.json"), "--out", str(tmp_path / "r.md")]) == 2
    assert "cannot read it as JSON" in capsys.readouterr().err and not (tmp_path / "r.md").exists()


def test_provenance_fields():
    p = provenance("cvq reproduce --seed 0")
    assert set(p) == {"command", "commit", "dirty", "versions", "machine"}
    assert p["commit"] is None or len(p["commit"]) == 40
    assert set(p["versions"]) == {"cvq", "numpy", "gymnasium", "pybullet", "python"}
    assert p["machine"]["cpus"] >= 1


def test_commands_rebuilt_from_settings():
    assert reproduce_command(Args()) == "cvq reproduce --seed 0"
    assert reproduce_command(Args.quick(seed=3)) == "cvq reproduce --seed 3 --quick"
    assert reproduce_command(Args(state_num=(11, 11), out="elsewhere", workers=1)) == \
        "cvq reproduce --seed 0 --set state_num=11,11"
    assert seed_ranges([0, 1, 2, 5, 7, 8]) == "0-2,5,7-8"
    assert study_command({"seeds": [0, 1], "quick": True, "set": {"alpha": 0.1},
                          "sweep": {"state_num": [[9, 9], [11, 11]]}}) == \
        'cvq study --seeds 0-1 --quick --set alpha=0.1 --sweep "state_num=(9,9),(11,11)"'


def test_old_method_names_read_back():
    assert list(renamed_methods({"cvq": 1, "cvq_refined": 2, "dataset": 3})) == ["cvq", "cvq_annealed", "dataset"]
    both = {"cvq_refined": 1, "cvq_annealed": 2}
    assert renamed_methods(both) == both  # never overwrite a current key


def test_a_run_file_with_the_old_name_resumes(tmp_path):
    from cvq.paper.study import Study, load_run
    from cvq.paper.study.store import save_run

    study = Study([0], quick=True)
    (spec,) = study.runs()
    config = study.config({})
    save_run(tmp_path, spec, config, {"metrics": {"cvq_refined": {"success_rate": 1.0}}})
    d = load_run(tmp_path / "runs" / "seed-0.json", spec, config)
    assert d is not None and list(d["metrics"]) == ["cvq_annealed"]


@pytest.mark.parametrize("seeds", [[3], [0, 2, 4]])
def test_seed_ranges_read_back(seeds):
    from cvq.paper.study.settings import parse_seeds

    assert parse_seeds(seed_ranges(seeds)) == seeds


def _curve_record(method, seed, frames, curve=None, ret=None):
    r = {"task": "CartPole-v1", "method": method, "seed": seed, "frames": frames, "experience_s": 1.0,
         "learning_s": 1.0, "metrics": {"mean_return": curve[-1][1] if curve else ret}}
    if curve:
        r["curve"] = curve
    return r


def test_learning_curves_from_records(tmp_path):
    from cvq.paper.curves import curves, frames_to_threshold

    records = [  # an online method: a 100k run per seed (and its 25k cell, a prefix); an offline one per budget
        _curve_record("tiles", 0, 100_000, [[5_000, 10.0], [25_000, 200.0], [100_000, 500.0]]),
        _curve_record("tiles", 0, 25_000, [[5_000, 10.0], [25_000, 200.0]]),
        _curve_record("tiles", 1, 100_000, [[5_000, 30.0], [25_000, 480.0], [100_000, 400.0]]),
        _curve_record("cvq", 0, 25_000, ret=100.0), _curve_record("cvq", 0, 100_000, ret=300.0),
        _curve_record("cvq", 0, 400_000, ret=50.0)]
    cs = curves(records, max_frames=100_000)
    tiles, cvq = cs[("CartPole-v1", "tiles")], cs[("CartPole-v1", "cvq")]
    assert tiles["online"] and tiles["frames"] == [5_000, 25_000, 100_000] and tiles["seeds"] == [0, 1]
    assert tiles["returns"].tolist() == [[10.0, 200.0, 500.0], [30.0, 480.0, 400.0]]
    assert not cvq["online"] and cvq["frames"] == [25_000, 100_000]  # 400k is past the curve's end
    assert frames_to_threshold(tiles, 475) == [100_000, 25_000] and frames_to_threshold(cvq, 475) == [None]
    bench = {"bench": "bench/classic.py", "provenance": PROV, "records": records}
    (tmp_path / "classic.json").write_text(json.dumps(bench))
    out = tmp_path / "docs" / "results.md"
    assert results.main(["--metrics", str(tmp_path / "none.json"), "--bench", str(tmp_path / "classic.json"),
                         "--out", str(out)]) == 0
    text = out.read_text()
    assert "### Learning curves" in text and "| tiles | 2 | 20.0 (10 / 30) | 340.0 (200 / 480) | 450.0 (400 / 500) |" in text
    assert "| cvq (offline) | 1 |  | 100.0 | 300.0 |" in text
    figure = results.curves_figure_name(out, tmp_path / "classic.json")
    assert f"]({figure})" in text and (out.parent / figure).stat().st_size > 0
