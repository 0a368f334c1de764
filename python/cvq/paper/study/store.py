"""The study's files: run files (written atomically with :func:`cvq.persist.write_atomic`), the
checks that a run file or a folder belongs to this study (resume), and the output folder's."""
from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any, Dict, List, Optional

from cvq.paper.metrics import renamed_methods
from cvq.paper.study.model import RunSpec, Study
from cvq.paper.study.settings import StudyError
from cvq.paper.study.stats import methods_of
from cvq.persist import write_atomic

__all__ = ["STUDY_FORMAT", "RUN_FORMAT", "FORMAT_VERSION", "write_json", "run_path", "save_run", "load_run",
           "finished_runs", "check_resume", "check_run_files", "check_writable", "remove_empty", "check_out_name",
           "kept_runs"]

STUDY_FORMAT = "cvq-study"
RUN_FORMAT = "cvq-study-run"
FORMAT_VERSION = 1


def write_json(path: Path, obj: Any) -> None:
    write_atomic(path, (json.dumps(obj, indent=1) + "\n").encode())


def run_path(out: Path, spec: RunSpec) -> Path:
    return out / "runs" / f"{spec.id}.json"


def save_run(out: Path, spec: RunSpec, config: Dict[str, Any], res: Dict[str, Any]) -> None:
    """A finished run's file (and its figures, when the run sent them)."""
    path = run_path(out, spec)
    for name, data in res.get("figures", {}).items():
        write_atomic(path.with_suffix("") / name, data)
    write_json(path, {"format": RUN_FORMAT, "version": FORMAT_VERSION, "run": spec.id, "group": spec.group,
                       "seed": spec.seed, "config": config, "status": "ok", "metrics": res["metrics"]})


def load_run(path: Path, spec: RunSpec, config: Dict[str, Any]) -> Optional[Dict[str, Any]]:
    """The run file at ``path`` if it is whole, finished and of this run and settings; else None
    (a damaged, partial, failed or foreign file is redone, never trusted). Methods stored
    under an earlier name (:data:`cvq.paper.metrics.OLD_METHOD_NAMES`) come back renamed."""
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    ok = (isinstance(d, dict) and d.get("format") == RUN_FORMAT and d.get("status") == "ok"
          and d.get("run") == spec.id and d.get("seed") == spec.seed and d.get("config") == config
          and bool(methods_of(d.get("metrics"))))
    if not ok:
        return None
    d["metrics"] = renamed_methods(d["metrics"])  # a run file written before a method's rename
    return d


def _diff(there: Any, here: Any, prefix: str = "") -> List[str]:
    """The keys whose values differ, as ``key: A there, B here``."""
    if isinstance(there, dict) and isinstance(here, dict):
        out = []
        for k in list(there) + [k for k in here if k not in there]:
            if k not in here:
                out.append(f"{prefix}{k}: {_fmt_json(there[k])} there, not here")
            elif k not in there:
                out.append(f"{prefix}{k}: not there, {_fmt_json(here[k])} here")
            else:
                out.extend(_diff(there[k], here[k], f"{prefix}{k}."))
        return out
    return [] if there == here else [f"{prefix.rstrip('.')}: {_fmt_json(there)} there, {_fmt_json(here)} here"]


def _fmt_json(v: Any) -> str:
    return json.dumps(v) if not isinstance(v, str) else v


def finished_runs(out: Path) -> List[Path]:
    """The run files under ``out/runs`` that say a run finished (of any study)."""
    found = []
    for path in sorted((out / "runs").rglob("*.json")) if (out / "runs").is_dir() else []:
        try:
            d = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(d, dict) and d.get("format") == RUN_FORMAT and d.get("status") == "ok":
            found.append(path)
    return found


def check_resume(out: Path, study: Study, resume: bool) -> None:
    """Refuse a folder that holds another study, or any study without --resume (a folder holds a
    study once one of its runs finished)."""
    path = out / "study.json"
    if not finished_runs(out):
        return  # a study that finished no run (all failed, or stopped first) does not claim its folder
    if not resume:
        raise StudyError(f"--out {out}: already holds a study: pass --resume to continue it, or "
                         f"choose another folder")
    try:
        prev = json.loads(path.read_text())
    except (OSError, ValueError):
        return  # no readable study.json: every run file is still checked against its settings
    if not isinstance(prev, dict) or prev.get("format") != STUDY_FORMAT:
        raise StudyError(f"--resume: {path} is not a cvq study")
    there = {k: v for k, v in prev.get("study", {}).items() if k not in ("seeds", "figures")}
    here = {k: v for k, v in study.describe().items() if k not in ("seeds", "figures")}
    diffs = _diff(there, here) or _diff({g["label"]: g["config"] for g in prev.get("groups", [])},
                                        {label: study.config(v) for label, v in study.groups()})
    if diffs:
        raise StudyError(f"--resume: {out} holds a study with other settings ({'; '.join(diffs[:3])}"
                         f"{'; ...' if len(diffs) > 3 else ''}): use another --out")


def check_run_files(out: Path, study: Study) -> None:
    """A run file of this study's id but other settings (a study.json lost or replaced) is refused."""
    configs = {label: study.config(values) for label, values in study.groups()}
    for spec in study.runs():
        path = run_path(out, spec)
        try:
            d = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(d, dict) and d.get("format") == RUN_FORMAT and d.get("status") == "ok" \
                and isinstance(d.get("config"), dict) and d["config"] != configs[spec.group]:
            diffs = _diff(d["config"], configs[spec.group])
            raise StudyError(f"--resume: {path} was run with other settings ({'; '.join(diffs[:3])}): "
                             f"use another --out")


def check_out_name(out: Any) -> None:
    """An empty ``--out`` would be the working folder: refused."""
    if not str(out).strip():
        raise StudyError("--out: the folder name is empty; name a folder (--out . for the working folder)")


def kept_runs(out: Path) -> str:
    """What an interrupted study kept, naming only folders that exist."""
    n = len(finished_runs(out))
    if n:
        return f"the {n} finished run{'s' if n != 1 else ''} are kept in {out / 'runs'} (continue with --resume)"
    return f"no run had finished{f'; {out} holds no results' if out.is_dir() else ''}"


def check_writable(out: Path) -> List[Path]:
    """Make ``out`` (and runs/) and write a test file; return the folders created (to remove them
    if a later check fails, so that bad input leaves nothing behind). A folder that holds a
    ``cvq reproduce`` run's files is refused: a folder holds one run or one study."""
    from cvq.paper.run_folder import run_files

    if out.exists() and not out.is_dir():
        raise StudyError(f"--out {out}: exists and is not a folder")
    found = run_files(out)
    if found:
        raise StudyError(f"--out {out}: holds the files of a `cvq reproduce` run ({found[0].name}, ...); "
                         f"choose another folder")
    created = [p for p in [*reversed(out.parents), out, out / "runs"] if not p.exists()]
    try:
        (out / "runs").mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out / "runs", prefix=".cvq-write-test-"):
            pass
    except OSError as e:
        remove_empty(created)
        raise StudyError(f"--out {out}: cannot write there ({e.strerror or e})") from None
    return created


def remove_empty(folders: List[Path]) -> None:
    for p in reversed(folders):
        try:
            p.rmdir()
        except OSError:
            pass
