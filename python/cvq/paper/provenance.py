"""Where a result came from: the command that makes it again, the commit, the versions and the
machine. ``metrics.json`` (``cvq reproduce``), ``study.json`` (``cvq study``) and the benches'
``--json`` files keep it under ``provenance``; ``python -m cvq.paper.results`` prints it beside
every table."""
from __future__ import annotations

import dataclasses
import importlib.metadata
import os
import platform
import subprocess
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Sequence

__all__ = ["LIBRARIES", "provenance", "git_commit", "versions", "machine", "reproduce_command",
           "study_command", "seed_ranges"]

#: the distributions whose versions a record keeps (None when one is not installed)
LIBRARIES = ("cvq", "numpy", "gymnasium", "pybullet")

#: fields of Args that say where and how a run works, not what it computes
_NOT_RESULTS = ("out", "seed", "workers", "progress", "figures", "task")


def provenance(command: Optional[str]) -> Dict[str, Any]:
    """``command`` (the command line that makes the result again), the git commit of the cvq
    source (:func:`git_commit`), the versions (:func:`versions`) and the machine (:func:`machine`)."""
    return {"command": command, **git_commit(), "versions": versions(), "machine": machine()}


def git_commit(where: Optional[Path] = None) -> Dict[str, Any]:
    """``{"commit": sha, "dirty": bool}`` of the git checkout holding cvq's package (``where``:
    another folder), or ``{"commit": None, "dirty": None}`` when cvq is not run from a checkout
    (an installed wheel) or git is missing. ``dirty``: tracked files differ from the commit."""
    where = Path(where) if where is not None else Path(__file__).resolve().parents[1]
    try:
        # the package's own file must be tracked: a wheel inside some other repository is not a checkout
        subprocess.run(["git", "-C", str(where), "ls-files", "--error-unmatch", "__init__.py"],
                       capture_output=True, check=True, timeout=10)
        sha = subprocess.run(["git", "-C", str(where), "rev-parse", "HEAD"], capture_output=True, text=True,
                             check=True, timeout=10).stdout.strip()
        status = subprocess.run(["git", "-C", str(where), "status", "--porcelain", "--untracked-files=no"],
                                capture_output=True, text=True, check=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": sha or None, "dirty": bool(status.strip()) if sha else None}


def versions(libraries: Sequence[str] = LIBRARIES) -> Dict[str, Optional[str]]:
    """The installed version of each distribution in ``libraries``, and Python's."""
    out: Dict[str, Optional[str]] = {}
    for name in libraries:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    out["python"] = platform.python_version()
    return out


def machine() -> Dict[str, Any]:
    """The operating system, the processor architecture and the number of CPUs."""
    return {"platform": platform.platform(), "architecture": platform.machine(), "cpus": os.cpu_count()}


def _value(v: Any) -> str:
    if isinstance(v, (tuple, list)):
        return ",".join(_value(x) for x in v)
    return str(v)


def _changed(args: Mapping[str, Any], base: Mapping[str, Any]) -> list:
    return [f"--set {k}={_value(v)}" for k, v in args.items()
            if k in base and k not in _NOT_RESULTS and _value(v) != _value(base[k])]


def reproduce_command(config: Any) -> str:
    """The ``cvq reproduce`` command whose settings are ``config`` (an ``Args``, or the dict of
    one as ``metrics.json`` keeps it): ``--seed``, ``--quick`` when that needs fewer ``--set``,
    and a ``--set`` for every other field that differs from the defaults. The output folder,
    workers and progress bars change no result and are left out."""
    from cvq.paper.args import Args

    cfg = dataclasses.asdict(config) if isinstance(config, Args) else dict(config)
    task = cfg.get("task", "chase")
    full = _changed(cfg, dataclasses.asdict(Args(task=task)))
    quick = _changed(cfg, dataclasses.asdict(Args.quick(task=task)))
    sets = quick if len(quick) < len(full) else full
    return " ".join(["cvq reproduce"] + ([f"--task {task}"] if task != "chase" else [])
                    + [f"--seed {cfg.get('seed', 0)}"] + (["--quick"] if sets is quick else []) + sets)


def seed_ranges(seeds: Sequence[int]) -> str:
    """Seeds as ``cvq study --seeds`` reads them: ``[0, 1, 2, 5]`` -> ``"0-2,5"``."""
    parts, i = [], 0
    seeds = list(seeds)
    while i < len(seeds):
        j = i
        while j + 1 < len(seeds) and seeds[j + 1] == seeds[j] + 1:
            j += 1
        parts.append(str(seeds[i]) if i == j else f"{seeds[i]}-{seeds[j]}")
        i = j + 1
    return ",".join(parts)


def study_command(described: Mapping[str, Any]) -> str:
    """The ``cvq study`` command of a study (``Study.describe()``, as study.json keeps it)."""
    words = ["cvq study", f"--seeds {seed_ranges(described['seeds'])}"]
    if described.get("quick"):
        words.append("--quick")
    task = described.get("set", {}).get("task", "chase")
    if task != "chase":
        words.append(f"--task {task}")
    words += [f"--set {k}={_value(v)}" for k, v in described.get("set", {}).items() if k != "task"]
    for k, values in described.get("sweep", {}).items():
        tuples = any(isinstance(v, (list, tuple)) for v in values)
        text = ",".join(f"({_value(v)})" if tuples else _value(v) for v in values)
        words.append(f'--sweep "{k}={text}"' if tuples else f"--sweep {k}={text}")
    if described.get("figures"):
        words.append("--figures")
    return " ".join(words)
