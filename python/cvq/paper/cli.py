"""Command line: ``cvq reproduce [--out DIR] [--overwrite] [--seed N] [--quick] [--set KEY=VALUE ...]`` and
``cvq study --seeds 0-19 [--quick] [--set KEY=VALUE ...] [--sweep KEY=V1,V2,...] [--workers N]
[--ray [ADDRESS]] [--out DIR] [--resume] [--figures]`` (also ``python -m cvq``); ``cvq --version``.

Both commands take the settings (the fields of :class:`cvq.paper.experiment.Args`) with one
parser (:mod:`cvq.paper.study.settings`) and check them all (:func:`cvq.paper.experiment.check`)
before anything runs or is written: a bad value is one line on stderr and exit code 2."""
from __future__ import annotations

import argparse
import os
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import List, Optional

__all__ = ["main", "build_parser"]


class _Parser(argparse.ArgumentParser):
    """argparse exits with code 2 and a usage message on bad arguments; keep that, no traceback."""


def _seed(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}") from None
    if v < 0 or v >= 2**31:
        raise argparse.ArgumentTypeError(f"must be between 0 and 2^31-1, got {v}")
    return v


def _positive(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def build_parser() -> argparse.ArgumentParser:
    """The ``cvq`` argument parser (subcommands ``reproduce`` and ``study``)."""
    return _build()[0]


_LOCAL_RAY = "<local>"



def _add_study(sub) -> argparse.ArgumentParser:
    from cvq.paper.args import TASKS
    from cvq.paper.study.settings import MAX_STUDY_SEEDS, settings_help

    s = sub.add_parser("study", help="the reproduction over many seeds and settings, with confidence intervals",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       description="Run `cvq reproduce` for every seed and combination of swept settings, on the "
                                   "local cores (default) or a Ray cluster; keep each run's metrics in "
                                   "DIR/runs/ as it ends; aggregate them over the seeds (mean, std, 95% t "
                                   "interval, min, max) into DIR/study.json, a printed table and DIR/study.png.",
                       epilog="settings (the fields of cvq.paper.experiment.Args):\n" + settings_help())
    s.add_argument("--seeds", required=True, metavar="SEEDS",
                   help="seeds to run: a range 0-19, a list 0,3,7 or both 0-9,20-29 (at most "
                        f"{MAX_STUDY_SEEDS})")
    s.add_argument("--task", choices=TASKS, default="chase",
                   help="the experiment: chase (the paper's, default) or shoot (cvq/BallShoot-v0, docs/shoot.md)")
    s.add_argument("--quick", action="store_true", help="the small settings of `cvq reproduce --quick`")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a setting for every run, e.g. alpha=0.1 or state_num=11,11 (repeatable)")
    s.add_argument("--sweep", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="a setting taking each value in turn, one group of runs per combination; "
                        "tuples in parentheses: state_num=(9,9),(11,11) (repeatable)")
    s.add_argument("--workers", type=_positive, default=None, metavar="N",
                   help="runs at a time (default: the machine's cores; with --ray ADDRESS, tasks "
                        "submitted at a time, default all)")
    s.add_argument("--ray", nargs="?", const=_LOCAL_RAY, default=None, metavar="ADDRESS",
                   help="run each run as a Ray task on the cluster at ADDRESS (as `ray start --head` "
                        "prints it), or on a local Ray started for the study without ADDRESS; "
                        "needs pip install 'cvq[ray]'")
    s.add_argument("--out", default="runs/study", metavar="DIR", help="output folder (default: runs/study)")
    s.add_argument("--resume", action="store_true",
                   help="continue the study in DIR: skip its finished runs, redo damaged or failed ones")
    s.add_argument("--figures", action="store_true",
                   help="also write every run's figures 5-9 (to DIR/runs/.../seed-N/)")
    s.add_argument("--connect-timeout", type=float, default=30.0, metavar="S",
                   help="seconds to wait for the Ray cluster at ADDRESS (default: 30)")
    s.add_argument("--markdown", action="store_true",
                   help="print the results as Markdown tables (mean [95%% CI] per metric and method)")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    return s


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def _study(args: argparse.Namespace) -> int:
    previous = signal.signal(signal.SIGTERM, _interrupt)  # a batch system's stop: clean up as on Ctrl-C
    try:
        return _run_study(args)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _run_study(args: argparse.Namespace) -> int:
    from cvq.paper import study as st

    ray_address = None if args.ray in (None, _LOCAL_RAY) else args.ray
    try:
        st.check_out_name(args.out)
        sets = ([f"task={args.task}"] if args.task != "chase" else []) + list(args.set)
        spec = st.Study.parse(args.seeds, quick=args.quick, sets=sets, sweeps=args.sweep, figures=args.figures)
        if not args.connect_timeout > 0:
            raise st.StudyError(f"--connect-timeout must be > 0, got {args.connect_timeout}")
        t0 = time.perf_counter()
        result = st.run_study(spec, args.out, workers=args.workers, ray=args.ray is not None,
                              ray_address=ray_address, resume=args.resume, progress=not args.no_progress,
                              connect_timeout=args.connect_timeout)
    except st.StudyError as e:
        print(f"cvq study: error: {e}", file=sys.stderr)
        if isinstance(e, st.RayNotAnswering):  # a thread still waits inside ray.init: do not wait for it
            sys.stderr.flush()
            os._exit(2)
        return 2
    except KeyboardInterrupt:
        print(f"cvq study: interrupted; {st.kept_runs(Path(args.out).expanduser())}", file=sys.stderr)
        return 130
    except OSError as e:  # e.g. the disk filled up mid-study
        print(f"cvq study: error: {e}", file=sys.stderr)
        return 1
    print(st.format_markdown(result) if args.markdown else st.format_table(result))
    for f in result["failed"]:
        print(f"cvq study: run {f['run']} failed: {f['error']}", file=sys.stderr)
    out = Path(args.out).resolve()
    n_ok = sum(len(g["seeds"]) for g in result["groups"])
    failed = f", {len(result['failed'])} failed (errors in study.json)" if result["failed"] else ""
    figure = f", {out / 'study.png'}" if n_ok else ""  # no figure without a finished run
    print(f"\ncvq study: {n_ok} runs ({result['execution']['runs_resumed']} resumed){failed} in "
          f"{time.perf_counter() - t0:.0f} s; wrote {out / 'study.json'}{figure} and {out / 'runs'}/")
    return 1 if result["failed"] else 0


def _build() -> "tuple[argparse.ArgumentParser, argparse.ArgumentParser]":
    from cvq import __version__
    from cvq.paper.args import TASKS
    from cvq.paper.study.settings import REPRODUCE_FIELDS, settings_help

    p = _Parser(prog="cvq", description="Continuous Valued Q-learning (Takahashi, Takeda and Asada 1999).")
    p.add_argument("--version", action="version", version=f"cvq {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    r = sub.add_parser("reproduce", help="run the paper's section-4 ball-chasing experiment",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       description="Collect random experience on cvq/BallChase-v0, train continuous valued\n"
                                   "and standard Q-learning on it, compare their step responses and write\n"
                                   "figures 5-9, metrics.json and the data set to --out. --task shoot runs the\n"
                                   "shooting experiment on cvq/BallShoot-v0 instead (docs/shoot.md).",
                       epilog="settings (the fields of cvq.paper.experiment.Args):\n"
                              + settings_help(REPRODUCE_FIELDS))
    r.add_argument("--out", default="runs/reproduce", metavar="DIR",
                   help="output folder, created if missing (default: runs/reproduce); the run writes into a "
                        "staging folder beside it and moves its files in once it has finished")
    r.add_argument("--overwrite", action="store_true",
                   help="replace the files of another run in DIR (refused without it)")
    r.add_argument("--task", choices=TASKS, default="chase",
                   help="the experiment: chase (the paper's section 4, default) or shoot (shooting the ball "
                        "into a goal on cvq/BallShoot-v0, docs/shoot.md)")
    r.add_argument("--seed", type=_seed, default=0, metavar="N", help="seed of everything (default: 0)")
    r.add_argument("--quick", action="store_true",
                   help="small settings: fewer frames of collection, the analytic camera for the batch")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a setting, e.g. alpha=0.1, state_num=11,11, collect_goal=continue or "
                        "explore=representative (repeatable; on top of --quick)")
    r.add_argument("--workers", type=_positive, default=None, metavar="K",
                   help="processes for the collection streams and the batch evaluation (default: 2)")
    r.add_argument("--no-progress", action="store_true", help="no progress bars")
    _add_study(sub)
    return p, r


def _check_out(parser: argparse.ArgumentParser, out: str, overwrite: bool) -> Path:
    from cvq.paper.run_folder import RunFolderError, check_out

    try:
        path = check_out(out, overwrite)
    except RunFolderError as e:
        parser.error(str(e))
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".cvq-write-test-"):
            pass
    except OSError as e:
        parser.error(f"--out {out}: cannot write there ({e.strerror or e})")
    return path


def _reproduce_args(args: argparse.Namespace, Args):
    """The Args of ``cvq reproduce``: its options, then the --set settings (on top of --quick)."""
    from cvq.paper.study.settings import REPRODUCE_FIELDS, parse_settings

    kw = {"out": args.out, "seed": args.seed, "task": args.task, "progress": not args.no_progress,
          **parse_settings(args.set, REPRODUCE_FIELDS, "reproduce")}
    if args.workers is not None:
        kw["workers"] = args.workers
    return Args.quick(**kw) if args.quick else Args(**kw)


def main(argv: Optional[List[str]] = None) -> int:
    parser, sub = _build()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    if args.command == "study":
        return _study(args)
    if args.command == "reproduce":
        from cvq.paper.experiment import Args, check, run

        try:
            cfg = _reproduce_args(args, Args)
            check(cfg)
        except (TypeError, ValueError) as e:  # a setting: one line, nothing written
            print(f"cvq reproduce: error: {e}", file=sys.stderr)
            return 2
        from cvq.paper.run_folder import RunStopped

        out = _check_out(sub, args.out, args.overwrite)
        cfg.out = str(out)
        t0 = time.perf_counter()
        try:
            run(cfg, overwrite=args.overwrite)
        except RunStopped as e:
            kept = f"; the finished stages are kept in {e.partial}" if e.partial is not None else ""
            print(f"cvq: interrupted; {out} is unchanged{kept}", file=sys.stderr)
            return 130
        except KeyboardInterrupt:
            print("cvq: interrupted", file=sys.stderr)
            return 130
        except OSError as e:  # e.g. the disk filled up or the folder vanished mid-run
            print(f"cvq reproduce: error: {e}", file=sys.stderr)
            return 1
        print(f"\nwrote figures, metrics.json and dataset.npz to {out.resolve()} "
              f"({time.perf_counter() - t0:.0f} s)")
        return 0
    return 2  # pragma: no cover


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
