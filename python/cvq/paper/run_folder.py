"""One run, one folder: ``cvq reproduce`` (:func:`cvq.paper.experiment.run`) writes into a fresh
staging folder beside its output folder and moves its files into place once it has finished.

A folder that already holds another run's files is refused unless ``overwrite`` is given; with
it, the old run's files are removed just before the new ones move in (other files are left
alone). Either way the folder never holds files of two runs. A run stopped part way (Ctrl-C)
leaves the output folder as it was and keeps its finished stages in the staging folder
(:class:`RunStopped` names it); a run that fails removes its staging folder. A folder that
holds a ``cvq study`` is never a run's folder.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator, List, Union

__all__ = ["RunFolderError", "RunStopped", "check_out", "run_files", "staged", "RUN_FILE_NAMES", "STAGING_PREFIX"]

#: the files a run writes besides its figures (``cvq.paper.experiment.FIGURE_FILES``) and agents
RUN_FILE_NAMES = ("dataset.npz", "metrics.json", "metrics.txt", "batch_runs.json")
STAGING_PREFIX = ".cvq-run-"


class RunFolderError(ValueError):
    """An output folder that cannot take the run: a one-line message, nothing written."""


class RunStopped(KeyboardInterrupt):
    """A run stopped part way (Ctrl-C): the output folder is unchanged; ``partial`` is the staging
    folder that keeps the finished stages (None when no stage had finished)."""

    def __init__(self, partial: Union[Path, None]) -> None:
        super().__init__()
        self.partial = partial


def _is_run_file(name: str) -> bool:
    from cvq.paper.experiment import FIGURE_FILES

    return name in RUN_FILE_NAMES or name in FIGURE_FILES.values() or (
        name.startswith("agent_") and name.endswith(".npz"))


def run_files(folder: Path) -> List[Path]:
    """The files of a run in ``folder`` (its data set, agents, metrics and figures), sorted."""
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if p.is_file() and _is_run_file(p.name))


def check_out(out: Union[str, "os.PathLike[str]"], overwrite: bool = False) -> Path:
    """The output folder ``out`` as a Path, if a run may write there: not an empty name, not a
    file, not a study's folder, and holding no other run's files unless ``overwrite``. Raises
    :class:`RunFolderError`; touches nothing."""
    text = os.fspath(out)
    if not text.strip():
        raise RunFolderError("--out: the folder name is empty; name a folder (--out . for the working folder)")
    path = Path(text).expanduser()
    if path.exists() and not path.is_dir():
        raise RunFolderError(f"--out {text}: exists and is not a folder")
    if (path / "study.json").exists() or (path / "runs").is_dir():
        raise RunFolderError(f"--out {text}: holds a cvq study (study.json, runs/); choose another folder")
    found = run_files(path)
    if found and not overwrite:
        names = ", ".join(p.name for p in found[:4]) + (", ..." if len(found) > 4 else "")
        raise RunFolderError(f"--out {text}: holds the files of another run ({names}); pass --overwrite to "
                             f"replace them, or choose another folder")
    return path


@contextmanager
def staged(out: Path) -> Iterator[Path]:
    """A fresh staging folder beside ``out`` (same file system, so files move by rename); on a
    normal exit its files replace the run files in ``out``. Ctrl-C raises :class:`RunStopped`
    and keeps the staging folder if a stage finished; any other error removes it."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f"{STAGING_PREFIX}{out.name}-", dir=out.parent))
    try:
        yield staging
    except KeyboardInterrupt:
        kept = any(staging.iterdir())
        if not kept:
            staging.rmdir()
        raise RunStopped(staging if kept else None) from None
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    _publish(staging, out)


def _publish(staging: Path, out: Path) -> None:
    """Move the staged files into ``out``: the old run's files go first, then the new ones move in
    by rename, and the staging folder is removed."""
    out.mkdir(parents=True, exist_ok=True)
    for old in run_files(out):
        old.unlink()
    for new in sorted(staging.iterdir()):
        os.replace(new, out / new.name)
    staging.rmdir()
