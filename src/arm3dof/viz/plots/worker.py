"""A child process that draws a run's figure set beside the command that started it:
:class:`FigureWorker` starts it (``python -m arm3dof.viz.plots.worker``) and talks to it.

The child imports matplotlib and this package first, while its parent simulates; then it reads one
pickled job from its standard input — the runs (``label -> SimResult``), the directory and
the arguments of :func:`~.writing.write_figure_set` and the parent's logging levels —,
writes the figures with that same function (so the same bytes as in the parent, each file
atomically), and answers on its standard output with one pickled reply: ``("ok", paths,
records)`` or ``("error", traceback, records)``, ``records`` the log records the drawing
emitted at the parent's levels, for the parent to emit. An empty standard input (the parent
ended, or drew the figures itself) ends it without drawing.
"""

from __future__ import annotations

import contextlib
import gc
import logging
import os
import pickle
import subprocess
import sys
import threading
import traceback
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["FigureWorker", "start_worker"]

logger = logging.getLogger(__name__)


def start_worker() -> FigureWorker | None:
    """A child for a run's figure set where it can gain: a machine with more than one core,
    one of them idle (:func:`_busy_elsewhere`); else None (the figures are drawn in this
    process). One child, not two: on two cores a second one's start-up (Python, NumPy,
    matplotlib: about half a second of CPU) cost about what drawing half the set beside the
    first saved, and more beside a busy process."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    if cores < 2 or _busy_elsewhere() > cores - 2:
        return None
    return FigureWorker.start()


def _busy_elsewhere() -> float:
    """How many cores other processes keep busy now: the runnable tasks but this one
    (``/proc/loadavg``'s fourth field, a snapshot), else the one-minute load average.

    A child only pays where a core is idle: beside a busy process on two cores its
    start-up competes with this process for the CPU and the command ends about 0.2 s later
    than with the figures drawn here (``scripts/bench_commands.py --load``)."""
    try:
        with open("/proc/loadavg", encoding="ascii") as f:
            return max(0.0, float(f.read().split()[3].split("/")[0]) - 1.0)
    except (OSError, ValueError, IndexError):
        pass
    try:
        return float(os.getloadavg()[0])
    except (AttributeError, OSError):
        return 0.0


#: The child's command: the current directory taken off ``sys.path`` first (``python -m``
#: and ``-c`` put it there, ahead of ``PYTHONPATH``: a ``random.py`` or a copy of arm3dof in
#: the directory a user runs arm3dof from would be imported by the child).
_LAUNCH = ("import sys; sys.path[:1] = [] if sys.path[:1] == [''] else sys.path[:1]; "
           "from arm3dof.viz.plots.worker import main; raise SystemExit(main())")


class FigureWorker:
    """The parent's side: a child process drawing the figure set of a run (see the module).

    Started before the run is simulated, it imports matplotlib meanwhile, on another core;
    :func:`arm3dof.studies.experiment.write_run` hands it the results (:meth:`submit`) and
    writes the scene while it draws, then takes its answer (:meth:`result`). It draws with
    the same function, so the same bytes, each file atomically, into the run's staging
    directory. Whatever goes wrong with it (it cannot start, dies, fails), the figures are
    drawn in this process instead; :meth:`close` ends it (also when the run fails, before
    its directory is removed).
    """

    def __init__(self, proc: subprocess.Popen[bytes]) -> None:
        self._proc = proc
        self._sent = False
        self._feeder: threading.Thread | None = None

    @classmethod
    def start(cls) -> FigureWorker | None:
        """Start the child process; None if it cannot be started."""
        if not sys.executable:
            return None
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parents[3])  # the directory holding arm3dof/
        env["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [env.get("PYTHONPATH")])])
        try:
            proc = subprocess.Popen([sys.executable, "-c", _LAUNCH],
                                    stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                    stderr=subprocess.DEVNULL, env=env)
        except OSError as exc:
            logger.debug("figure worker not started: %s", exc)
            return None
        return cls(proc)

    def submit(self, runs: Mapping[str, Any], out: Path, **kwargs: Any) -> bool:
        """Hand the child the figure set of ``runs`` (label -> SimResult) to write into
        ``out`` (``kwargs``: the other arguments of :func:`~.writing.write_figure_set`);
        False if it cannot be given. ``out`` must exist:
        the child never makes it, so a run given up meanwhile leaves nothing. The job is
        written by a thread of this process: the child reads it when its imports are
        done, and this one goes on meanwhile."""
        levels = {name: logging.getLogger(name or None).getEffectiveLevel()
                  for name in ("", "py.warnings")}
        try:
            job = pickle.dumps((dict(runs), str(out), kwargs, levels),
                               protocol=pickle.HIGHEST_PROTOCOL)
        except (pickle.PicklingError, AttributeError, TypeError) as exc:
            logger.debug("figure worker not given the figures: %s", exc)
            self.close()
            return False
        self._feeder = threading.Thread(target=self._feed, args=(job,), daemon=True,
                                        name="arm3dof-figure-job")
        self._feeder.start()
        self._sent = True
        return True

    def _feed(self, job: bytes) -> None:
        stdin = self._proc.stdin
        try:
            assert stdin is not None
            stdin.write(job)
            stdin.close()
        except (OSError, ValueError) as exc:  # the child ended (result() then redraws)
            logger.debug("figure worker did not take the job: %s", exc)

    def result(self) -> list[Path] | None:
        """The figures the child wrote (after it emitted its log records here), or None if
        it wrote none (then they are to be drawn here)."""
        if not self._sent:
            return None
        try:
            assert self._proc.stdout is not None
            status, payload, records = pickle.load(self._proc.stdout)
            self._proc.wait()
            if self._feeder is not None:
                self._feeder.join()
        except Exception as exc:  # noqa: BLE001 - whatever it is, the figures are redrawn
            logger.debug("figure worker gave no answer: %s", exc)
            self.close()
            return None
        if status != "ok":
            logger.debug("figure worker failed; drawing here:\n%s", payload)
            return None
        for record in records:
            logging.getLogger(record.name).handle(record)
        return [Path(p) for p in payload]

    def close(self) -> None:
        """End the child if it still runs (terminate, then kill) and close its pipes."""
        proc = self._proc
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if self._feeder is not None:  # its write fails once the child is gone
            self._feeder.join(timeout=5)
        for stream in (proc.stdin, proc.stdout):
            if stream is not None:
                with contextlib.suppress(OSError, ValueError):
                    stream.close()


class _Keep(logging.Handler):
    """Keeps the log records, made picklable (the message formatted, no arguments)."""

    def __init__(self) -> None:
        super().__init__()
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        record.msg, record.args = record.getMessage(), None
        if record.exc_info:
            record.exc_text = logging.Formatter().formatException(record.exc_info)
            record.exc_info = None
        self.records.append(record)


def _draw(job: tuple[Any, str, dict[str, Any], dict[str, int]]) -> tuple[str, Any, list]:
    from .writing import write_figure_set

    runs, out, kwargs, levels = job
    if not Path(out).is_dir():  # the run was given up meanwhile: never made again here
        return "error", f"{out} is gone", []
    keep = _Keep()
    root = logging.getLogger()
    root.addHandler(keep)
    for name, level in levels.items():
        logging.getLogger(name or None).setLevel(level)
    logging.captureWarnings(True)
    try:
        paths = write_figure_set(runs, out, **kwargs)
        return "ok", [str(p) for p in paths], keep.records
    except BaseException as exc:  # noqa: BLE001 - reported to the parent, which redraws
        return "error", "".join(traceback.format_exception(exc)), keep.records


def _light_artists() -> None:
    """In this process only: matplotlib's artist classes without the ``set()`` signature and
    docstring it writes for each when it is imported (each from an inspection of all its
    setters: a third of matplotlib's import). They serve ``help()``, which nothing calls
    here; ``set()`` itself is unchanged, and the figures are the same bytes (the tests
    compare them with the parent's)."""
    import matplotlib.artist as artist

    if not hasattr(artist.Artist, "_update_set_signature_and_docstring"):
        return

    def _mark(cls: Any) -> None:
        cls.set._autogenerated_signature = True  # what subclasses look for

    artist.Artist._update_set_signature_and_docstring = classmethod(_mark)  # type: ignore


def _die_with_parent() -> None:
    """Linux: have the kernel send this child SIGTERM when its parent ends (a parent killed
    by a signal it does not handle, or SIGKILL, would otherwise leave it drawing into a
    directory nobody will claim)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes
        import signal

        pr_set_pdeathsig = 1  # <linux/prctl.h>
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGTERM))
    except (OSError, AttributeError):
        pass


def main() -> int:
    """Import, read the job, draw, answer (see the module); the process then ends at once
    (its files are written and closed: nothing is left for the interpreter's exit, whose
    passes over matplotlib's objects would keep the parent waiting). The garbage collector
    is off throughout: its passes over matplotlib's import and the figures' artists cost a
    tenth of the import, for the little memory the child holds until it ends."""
    parent = os.getppid()
    _die_with_parent()
    if os.getppid() != parent:  # it ended before the wish was made
        return 0
    gc.disable()
    _light_artists()
    from . import writing  # noqa: F401  - matplotlib, while the parent simulates

    try:
        job = pickle.load(sys.stdin.buffer)
    except (EOFError, OSError):
        return 0
    reply = _draw(job)
    try:
        pickle.dump(reply, sys.stdout.buffer, protocol=pickle.HIGHEST_PROTOCOL)
        sys.stdout.buffer.flush()
    except (OSError, pickle.PicklingError):
        return 1
    os._exit(0)


if __name__ == "__main__":
    raise SystemExit(main())
