"""Run directories: where a command writes, and how it never leaves half a directory, never
replaces what it did not write, and never shares it with another writer.

:func:`claim_out_dir` checks ``--out`` (or picks a fresh ``runs/<stem>-<time>``) and takes
its lock (:mod:`arm3dof.outputs.lock`) before the command does any work; :func:`check_out`
is the check alone. An output directory may be new, an empty directory, or — with
``--force`` — a directory arm3dof wrote (it holds one of :data:`MARKERS`); never a file,
a symbolic link (dangling or not), a device, FIFO or socket, nor ``.``, ``..``, the working
directory or one of its ancestors, nor anywhere inside arm3dof's own package directory
(its shipped scenarios and robots are read from there). :class:`Staging` writes the run
in a hidden sibling directory and moves it into place only when everything is written, so
a reader (or a killed run) never sees a partial one.
"""

from __future__ import annotations

import os
import shutil
import stat
import time
from pathlib import Path

from ..exceptions import ConfigError, OutputError
from .atomic import describe_mode, make_dir
from .lock import OutputLock

__all__ = ["MARKERS", "PACKAGE_DIR", "Staging", "check_out", "choose_out_dir", "claim_out_dir"]

#: Files that show a directory was written by arm3dof (run, compare, tune; a tuning run
#: still going or killed; a sweep).
MARKERS = ("manifest.json", "checkpoint.npz", "sweep.json")


#: arm3dof's own package directory (resolved): never an output's place
PACKAGE_DIR = Path(os.path.realpath(Path(__file__).resolve().parent.parent))


def _refuse_inside_package(path: Path, flag: str | None) -> None:
    """Refuse ``path`` inside :data:`PACKAGE_DIR` (``flag`` None: the default directory)."""
    real = Path(os.path.realpath(path))  # links resolved, missing parts appended
    if real == PACKAGE_DIR or real.is_relative_to(PACKAGE_DIR):
        what, fix = ((f"{flag} {path}", "give a directory elsewhere, e.g. runs/my-run")
                     if flag else (f"the default output directory {path}",
                                   "run arm3dof from another directory or give --out"))
        raise OutputError(f"{what} is inside arm3dof's own package directory "
                          f"({PACKAGE_DIR}), which holds its shipped scenarios and robots; "
                          f"{fix}")


def _is_ours(path: Path) -> bool:
    return any((path / m).is_file() and not (path / m).is_symlink() for m in MARKERS)


def check_out(path: str | Path, force: bool = False, flag: str = "--out") -> Path:
    """Refuse an output directory that may not be written (see the module docstring).

    Raises:
        ConfigError: ``path`` is a file, or a non-empty directory and ``force`` is False.
        OutputError: a link, device, FIFO or socket; ``.``, ``..``, the working directory
            or an ancestor of it; or (with ``force``) a non-empty directory arm3dof did
            not write.
    """
    path = Path(path)
    if path.name in ("", ".", ".."):
        raise OutputError(f"{flag} {path} ends in '.' or '..' (or is a root), which is never "
                          "an output directory; give a new directory, e.g. runs/my-run")
    real, cwd = Path(os.path.realpath(path)), Path(os.path.realpath(os.getcwd()))
    if real == cwd or cwd.is_relative_to(real):
        raise OutputError(f"{flag} {path} is the working directory or one of its "
                          "parents; give a new directory")
    _refuse_inside_package(path, flag)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return path
    except OSError as exc:
        raise OutputError(f"cannot write the output directory {path}: {exc}") from None
    if stat.S_ISREG(st.st_mode):
        raise ConfigError(f"{flag} {path} is a file, not a directory")
    if not stat.S_ISDIR(st.st_mode):
        raise OutputError(f"{flag} {path} is {describe_mode(st.st_mode)}; an output "
                          "directory is never written through or over one")
    try:
        empty = not any(path.iterdir())
    except OSError as exc:
        raise OutputError(f"cannot read the output directory {path}: {exc}") from None
    if not empty and not force:
        raise ConfigError(f"output directory {path} exists and is not empty; use --force")
    if not empty and not _is_ours(path):
        raise OutputError(f"{flag} {path} exists and was not written by arm3dof (it holds "
                          f"no {' or '.join(MARKERS)}); --force replaces only arm3dof's "
                          "own output directories")
    return path


def choose_out_dir(out: str | Path | None, stem: str, force: bool = False,
                   root: str | Path = "runs") -> Path:
    """The output directory: ``out`` (checked by :func:`check_out`), or a new
    ``root/<stem>-<time>[-k]`` (not claimed: see :func:`claim_out_dir`)."""
    if out is not None:
        return check_out(out, force)
    base = Path(root) / f"{stem}-{time.strftime('%Y%m%d-%H%M%S')}"
    path, i = base, 1
    while os.path.lexists(path):
        i += 1
        path = base.with_name(f"{base.name}-{i}")
    return path


def _make_parent(path: Path) -> list[Path]:
    """Create the parents of ``path``; the directories created, outermost first."""
    missing = [d for d in reversed(path.parents) if not os.path.lexists(d)]
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot write the output directory {path}: {exc}") from None
    return missing


def claim_out_dir(out: str | Path | None, stem: str, force: bool = False,
                  root: str | Path = "runs", resume: bool = False) -> tuple[Path, OutputLock]:
    """The output directory (as :func:`choose_out_dir`) and its lock, held: the caller
    releases it (``lock.release()``, or ``with lock:``) when done. Parent directories it
    creates are removed again on release if the run wrote nothing (refused input leaves
    nothing behind).

    Args:
        resume: ``out`` is an existing directory of arm3dof's to continue in.

    Raises:
        ConfigError, OutputError: as :func:`check_out`; or another arm3dof process is
            writing the directory.
    """
    if out is not None:
        path = Path(out)
        if resume:
            check_out(path, force=True, flag="--resume")
        else:
            check_out(path, force)
        lock = OutputLock(path, created=_make_parent(path)).acquire()
        try:  # again, now that no other arm3dof process can change it
            if resume:
                check_out(path, force=True, flag="--resume")
            else:
                check_out(path, force)
        except BaseException:
            lock.release()
            raise
        return path, lock
    for _ in range(1000):
        path = choose_out_dir(None, stem, root=root)
        _refuse_inside_package(path, None)
        lock = OutputLock(path, created=_make_parent(path)).acquire()
        if not os.path.lexists(path):
            return path, lock
        lock.release()  # taken meanwhile by a command started in the same second
    raise OutputError(f"cannot find a free output directory for {stem} under {root}")


class Staging:
    """Write a run directory in a sibling temp dir, moved into place only when complete.
    Holds the lock on ``final`` from creation to :meth:`commit` or :meth:`abort`.

    Raises:
        OutputError: the parent of ``final`` cannot be created or written, or another
            arm3dof process is writing ``final``.
    """

    def __init__(self, final: Path) -> None:
        self.final = Path(final)
        _make_parent(self.final)
        self.lock = OutputLock(self.final).acquire()
        try:
            self.dir = make_dir(self.final)
        except BaseException:
            self.lock.release()
            raise

    def commit(self) -> Path:
        """Move the complete run into place. Into an existing directory (``--force``): the
        files the run does not write are copied into the staging directory, the old one is
        renamed aside and the new one renamed in, so a reader never sees old and new output
        files mixed."""
        try:
            return self._commit()
        except OSError as exc:
            raise OutputError(f"cannot write the output directory {self.final}: "
                              f"{exc.strerror or exc}") from None
        finally:
            self.lock.release()

    def _commit(self) -> Path:
        old = None
        if os.path.lexists(self.final):
            st = os.lstat(self.final)
            if not stat.S_ISDIR(st.st_mode):
                raise OutputError(f"{self.final} is {describe_mode(st.st_mode)} now; the run "
                                  f"is left in {self.dir}")
            entries = list(self.final.iterdir())
            if entries and not _is_ours(self.final):
                raise OutputError(f"{self.final} was filled by someone else meanwhile; the "
                                  f"run is left in {self.dir}")
            for p in entries:  # keep what the user had there (--force)
                if not (self.dir / p.name).exists():
                    if p.is_dir() and not p.is_symlink():
                        shutil.copytree(p, self.dir / p.name, symlinks=True)
                    else:
                        shutil.copy2(p, self.dir / p.name, follow_symlinks=False)
            old = self.final.with_name(f".{self.final.name}.old-{os.getpid()}")
            self.final.replace(old)
        self.dir.replace(self.final)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return self.final

    def abort(self) -> None:
        """Remove the staging directory (the run failed or was interrupted)."""
        shutil.rmtree(self.dir, ignore_errors=True)
        self.lock.release()

    def __enter__(self) -> Staging:
        return self

    def __exit__(self, kind: object, exc: object, tb: object) -> None:
        if kind is not None:
            self.abort()
