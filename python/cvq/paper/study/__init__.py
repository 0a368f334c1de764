"""``cvq study``: the reproduction over many seeds and settings, in parallel, with confidence intervals.

A study runs :func:`cvq.paper.experiment.run` (the ``cvq reproduce`` pipeline, called, not copied) once
for every seed and every combination of swept settings, on the local cores or on a Ray cluster,
keeps each run's metrics as soon as the run ends, and aggregates them over the seeds::

    cvq study --seeds 0-19                                  # the reproduction over 20 seeds
    cvq study --seeds 0-9 --quick --sweep alpha=0.1,0.2     # two groups of 10 runs
    cvq study --seeds 0-19 --ray 10.0.0.5:6379              # on a cluster (``ray start --head``)

From Python or a notebook::

    from cvq.paper.study import Study, run_study, format_table

    study = Study.parse(seeds="0-9", quick=True, sets=["batch_starts=20"], sweeps=["alpha=0.1,0.2"])
    result = run_study(study, "runs/study", workers=2)    # the content of study.json
    print(format_table(result))

**Settings** are the fields of :class:`cvq.paper.experiment.Args`, written ``KEY=VALUE`` and parsed by
the field's type (``alpha=0.1``, ``shuffle=true``, ``goal_tolerance=None``, ``state_num=11,11``;
a swept tuple is parenthesised: ``--sweep state_num=(9,9),(11,11)``). ``seed``, ``out``,
``workers``, ``progress`` and ``figures`` belong to the study and cannot be set.

**Parallelism.** The study parallelises over runs, one run per core: every run gets
``workers=1`` (its batch evaluation stays in its process, no pool inside a pool) and
``progress=False``; a run of the pipeline is single-threaded (the Rust core spawns no threads,
pybullet's TinyRenderer renders on one), so runs x 1 core fill the machine without
oversubscription. The local backend keeps ``workers`` ``spawn`` processes, each running one run
at a time (imports paid once per worker); the parent only writes files, so its memory stays
flat, and a worker that crashes (even by a segfault) fails its run only and is replaced. The
Ray backend submits each run as a task asking for one CPU, not retried.

**Files** under the output folder:

``runs/[GROUP/]seed-N.json``
    one per finished run, written atomically (temporary file + ``os.replace``): the run's
    ``metrics`` (the ``metrics.json`` of ``cvq reproduce``), its seed and resolved settings.
    With ``figures=True`` the run's figures go to ``runs/[GROUP/]seed-N/``.
``study.json``
    the study's settings, its status (``running``, ``interrupted``, ``complete``), per group and
    method the statistics over seeds of every metric, failed runs with their errors, and under
    ``execution`` everything that depends on the machine (backend, workers, times).
``study.png``
    per-seed points and 95% interval bars per method for success, final error, jerk and ball
    lost, one group per combination of swept settings.

**Modules.** ``settings`` (seeds and settings as text), ``model`` (:class:`Study`, :class:`RunSpec`,
groups and their resolved settings), ``backends`` (the worker, the pool, Ray), ``store`` (run
files, resume and folder checks), ``stats`` (the t interval, aggregation), ``report`` (table,
Markdown, figure) and ``orchestration`` (:func:`run_study`).

**Intervals.** The 95% confidence interval of the mean over seeds is Student's t interval,
``mean +- t(0.975, n-1) s / sqrt(n)``, intersected with the metric's range (rates in [0, 1],
errors and jerk >= 0; the true mean lies in that range, so the coverage is unchanged). t rather
than a bootstrap: it needs no resampling seed, so the same runs give the same ``study.json``
through any backend; and at 10-20 seeds the percentile bootstrap is known to be too narrow,
while the t interval is exact for normal data and close to nominal for sums of bounded ones.
"""
from __future__ import annotations

from cvq.paper.study.backends import RayNotAnswering, connect_ray, execute, pool_results, ray_results
from cvq.paper.study.model import RunSpec, Study
from cvq.paper.study.orchestration import run_study
from cvq.paper.study.report import format_markdown, format_table, plot_study
from cvq.paper.study.settings import StudyError, parse_seeds, parse_setting, parse_sweep, settings_help
from cvq.paper.study.stats import STUDY_METRICS, aggregate_runs, mean_interval, t_quantile
from cvq.paper.study.store import check_out_name, kept_runs, load_run

__all__ = ["Study", "StudyError", "RayNotAnswering", "RunSpec", "parse_seeds", "parse_setting", "parse_sweep",
           "run_study", "aggregate_runs", "format_table", "format_markdown", "plot_study", "t_quantile",
           "mean_interval", "STUDY_METRICS",
           # for scripts and tests: one run as a worker runs it, the backends, a run file
           "execute", "pool_results", "ray_results", "connect_ray", "load_run", "settings_help", "check_out_name",
           "kept_runs"]
