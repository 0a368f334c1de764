"""A study end to end: :func:`run_study` checks its input, picks the backend, runs what is not yet
finished, keeps every run's file as it ends and aggregates them into ``study.json`` and
``study.png``."""
from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Union

from cvq.paper.provenance import provenance, study_command
from cvq.paper.study.backends import (CONNECT_TIMEOUT_S, Results, check_address, connect_ray, import_ray,
                                      pool_results, ray_results)
from cvq.paper.study.model import RunSpec, Study, jsonable
from cvq.paper.study.report import plot_study
from cvq.paper.study.settings import StudyError
from cvq.paper.study.stats import aggregate_runs
from cvq.paper.study.store import (FORMAT_VERSION, STUDY_FORMAT, check_out_name, check_resume, check_run_files,
                                   check_writable, load_run, remove_empty, run_path, save_run, write_json)

__all__ = ["run_study"]


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


def run_study(study: Study, out: Union[str, Path], *, workers: Optional[int] = None, ray: bool = False,
              ray_address: Optional[str] = None, resume: bool = False, progress: bool = True,
              connect_timeout: float = CONNECT_TIMEOUT_S) -> Dict[str, Any]:
    """Run every run of ``study`` not yet finished in ``out``; return (and write to
    ``out/study.json``) the aggregated results, and draw ``out/study.png``.

    ``workers``: runs at a time (default: the machine's cores; with Ray and an address, the
    tasks submitted at a time, default all). ``ray``: use Ray (an existing connection in this
    process, else the cluster at ``ray_address``, else a local Ray with ``workers`` CPUs).
    ``resume``: continue the study in ``out`` (it must have the same settings).
    Bad input raises :class:`StudyError` before anything is written; Ctrl-C stops the runs in
    flight, keeps the finished ones and marks study.json ``interrupted``.
    """
    check_out_name(out)
    out = Path(out).expanduser()
    if workers is not None and workers < 1:
        raise StudyError(f"--workers must be >= 1, got {workers}")
    if ray:
        if ray_address is not None:
            check_address(ray_address)
        import_ray()
    check_resume(out, study, resume)
    check_run_files(out, study)
    created = check_writable(out)
    n_workers = workers or _cpus()
    started_ray = False
    try:
        if ray:
            started_ray = connect_ray(ray_address, n_workers, connect_timeout)
    except BaseException:
        remove_empty(created)
        raise
    try:
        if ray:
            in_flight = workers if ray_address else None  # a local Ray has n_workers CPUs
            execution = {"backend": "ray", "address": ray_address,
                         "workers": in_flight if ray_address else n_workers}
            return _run(study, out, lambda todo: ray_results(todo, in_flight), execution, progress)
        return _run(study, out, lambda todo: pool_results(todo, n_workers),
                    {"backend": "pool", "workers": n_workers}, progress)
    finally:
        if started_ray:
            import ray as ray_mod

            ray_mod.shutdown()


def _run(study: Study, out: Path, backend: Callable[[List[RunSpec]], Results],
         execution: Dict[str, Any], progress: bool) -> Dict[str, Any]:
    from tqdm.auto import tqdm  # type: ignore[import-untyped]

    t0 = time.perf_counter()
    specs = study.runs()
    configs = {label: study.config(values) for label, values in study.groups()}
    for stale in (out / "runs").rglob(".*.tmp"):
        stale.unlink(missing_ok=True)  # the temporary file of a write that was interrupted
    todo = [s for s in specs if load_run(run_path(out, s), s, configs[s.group]) is None]
    execution["runs_resumed"] = len(specs) - len(todo)
    write_json(out / "study.json", _header(study, configs, "running", execution))
    failed: List[Dict[str, Any]] = []
    results = backend(todo)
    bar = tqdm(total=len(specs), initial=len(specs) - len(todo), unit="run", desc="cvq study",
               disable=not progress, leave=False)
    try:
        for spec, res in results:
            if res["status"] == "ok":
                save_run(out, spec, configs[spec.group], res)
            else:
                failed.append({"run": spec.id, "group": spec.group, "seed": spec.seed,
                               "error": res["error"], "traceback": res.get("traceback", "")})
            bar.update(1)
    except KeyboardInterrupt:
        results.close()  # cancels the runs in flight before study.json says so
        execution["wall_s"] = round(time.perf_counter() - t0, 2)
        write_json(out / "study.json", {**_header(study, configs, "interrupted", execution), "failed": failed})
        raise
    finally:
        results.close()
        bar.close()
    execution["wall_s"] = round(time.perf_counter() - t0, 2)
    return _finish(study, out, specs, configs, failed, execution)


def _header(study: Study, configs: Dict[str, Dict[str, Any]], status: str,
            execution: Dict[str, Any]) -> Dict[str, Any]:
    from cvq import __version__

    return {"format": STUDY_FORMAT, "version": FORMAT_VERSION, "status": status, "cvq_version": __version__,
            "study": study.describe(), "provenance": provenance(study_command(study.describe())),
            "interval": "95% Student t interval of the mean over seeds, mean +- t(0.975, n-1) s/sqrt(n), "
                        "clipped to the metric's range",
            "groups": [{"label": label, "config": cfg} for label, cfg in configs.items()],
            "execution": execution}


def _finish(study: Study, out: Path, specs: List[RunSpec], configs: Dict[str, Dict[str, Any]],
            failed: List[Dict[str, Any]], execution: Dict[str, Any]) -> Dict[str, Any]:
    result = _header(study, configs, "complete", execution)
    run_s: Dict[str, Any] = {}
    groups = []
    for label, values in study.groups():
        runs = []
        for spec in (s for s in specs if s.group == label):
            d = load_run(run_path(out, spec), spec, configs[label])
            if d is not None:
                runs.append(d)
                run_s[spec.id] = d["metrics"].get("runtime_s", {}).get("total_s")
        groups.append({"label": label, "settings": jsonable(values), "config": configs[label],
                       "seeds": [r["seed"] for r in runs],
                       "failed_seeds": [f["seed"] for f in failed if f["group"] == label],
                       "methods": aggregate_runs(runs)})
    result["groups"] = groups
    result["failed"] = failed
    execution["run_s"] = run_s
    result["execution"] = execution
    write_json(out / "study.json", result)
    if any(g["seeds"] for g in groups):
        plot_study(result, out / "study.png")
    return result
