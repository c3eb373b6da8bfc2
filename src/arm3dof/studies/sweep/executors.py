"""Where a sweep's chunks run: in this process, on local processes, or on a Dask cluster.

Each executor takes an iterator of tasks and yields ``(chunk, rows)`` as chunks finish,
with at most ``2 × workers`` tasks in flight.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Generator, Iterator
from typing import Any

from ...exceptions import ConfigError
from . import chunk as _chunk
from .chunk import run_chunk

__all__ = ["EXECUTORS", "Results", "checked_chunk", "keep_freed_memory", "run_dask",
           "run_inprocess", "run_processes"]

EXECUTORS = ("inprocess", "processes", "dask")
Results = Generator[tuple[int, list[list[Any]]], None, None]

_CHECKED = threading.local()  # per thread: (id of the cached robot, its model's digest)


def _robot_digest() -> str:
    """The digest of the robot a worker thread has cached (computed once per robot)."""
    from ...robots.fingerprint import fingerprint_digest

    cached = getattr(_chunk._LOCAL, "robot", None)
    robot = cached[1] if cached else None
    seen = getattr(_CHECKED, "seen", None)
    if robot is None or seen is None or seen[0] is not robot:
        digest = fingerprint_digest(robot.model, limits=True) if robot is not None else ""
        _CHECKED.seen = (robot, digest)
    return _CHECKED.seen[1]


def checked_chunk(task: dict[str, Any]) -> list[list[Any]]:
    """:func:`~arm3dof.studies.sweep.chunk.run_chunk` on a robot whose model has the
    sweep's digest (``task["robot_model"]``): a worker's cached robot loaded from a URDF
    since edited is loaded again, and a worker whose file at that path holds another model
    (another machine of a Dask cluster) refuses the chunk instead of simulating another
    arm.

    Raises:
        ConfigError: the robot this worker loads has another model than the sweep's.
    """
    want = task.get("robot_model")
    if want is not None:
        _chunk.robot_from_spec(task["robot"])
        if _robot_digest() != want:
            _chunk._LOCAL.robot = None  # a stale cache: load the file again
            _chunk.robot_from_spec(task["robot"])
            if _robot_digest() != want:
                spec = task["robot"]
                raise ConfigError(f"sweep: the robot {spec.get('urdf', spec.get('name'))} "
                                  "loads another model here than the sweep started with "
                                  "(masses, inertias, kinematics, limits or friction); a "
                                  "sweep's chunks must simulate one arm")
    return run_chunk(task)


def run_inprocess(tasks: Iterator[dict[str, Any]]) -> Results:
    for task in tasks:
        yield task["chunk"], checked_chunk(task)


def keep_freed_memory() -> bool:
    """Let this process keep the memory it frees for its next arrays (glibc only; True if
    it took effect).

    Each chunk allocates tens of arrays of ~1.5 MB (the records of 64 runs, their metrics'
    temporaries) and frees them. glibc gives such blocks back to the kernel (``mmap``, or
    trimming the heap's top) and the next array then faults each of its pages in afresh: on
    a virtual machine that is a few microseconds a page, about a tenth of a sweep's time. Keeping
    blocks up to 32 MB on the heap and the heap untrimmed up to 256 MB removes those faults;
    the process's memory stays at its peak instead of falling between chunks. What the sweep
    computes does not change.
    """
    import ctypes
    import platform

    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    m_trim_threshold, m_mmap_threshold = -1, -3  # <malloc.h>
    return bool(mallopt(m_mmap_threshold, 32 << 20)) & bool(mallopt(m_trim_threshold, 256 << 20))


def _ignore_sigint() -> None:
    """A worker's initializer: Ctrl-C is the parent's to handle (it stops the workers); the
    worker keeps its freed memory (:func:`keep_freed_memory`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    keep_freed_memory()


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Ctrl-C held back while worker processes are started: they inherit SIGINT blocked
    from their start (and their initializer then ignores it), so a Ctrl-C to the process
    group does not print a KeyboardInterrupt traceback per worker, not even one still
    importing arm3dof. In this process a Ctrl-C that arrives meanwhile is only deferred: it
    is delivered when the block ends (ignoring it instead lost it when it came during one of
    the many submits of a fast sweep). Where signals cannot be blocked (not POSIX), SIGINT
    is ignored for the moment instead."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    if hasattr(signal, "pthread_sigmask"):
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            yield
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def run_processes(tasks: Iterator[dict[str, Any]],
               workers: int) -> Results:
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    pool = ProcessPoolExecutor(max_workers=workers,
                               mp_context=multiprocessing.get_context("spawn"),
                               initializer=_ignore_sigint)
    pending: dict[Any, int] = {}
    try:
        def fill() -> None:
            while len(pending) < 2 * workers:
                task = next(tasks, None)
                if task is None:
                    return
                with _sigint_ignored():  # submit starts the worker processes
                    pending[pool.submit(checked_chunk, task)] = task["chunk"]

        fill()
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in sorted(done, key=lambda f: pending[f]):
                chunk = pending.pop(fut)
                try:
                    rows = fut.result()
                except BrokenProcessPool as exc:
                    raise RuntimeError(
                        f"a sweep worker process died ({exc}); a script calling run_sweep("
                        "executor='processes') must guard its entry point with "
                        "if __name__ == '__main__':") from exc
                yield chunk, rows
            fill()
    finally:
        for fut in pending:
            fut.cancel()
        pool.shutdown(wait=True, cancel_futures=True)


def run_dask(tasks: Iterator[dict[str, Any]],
          address: Any) -> Results:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ConfigError("--dask needs Dask's distributed scheduler: "
                          "pip install 'dask[distributed]'") from None
    own = not isinstance(address, Client)
    if own:
        try:
            client = Client(address, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError(f"cannot connect to the Dask scheduler {address!r}: {exc}") from None
    else:
        client = address
    pending: dict[Any, int] = {}
    futures: list[Any] = []
    try:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))

        def submit() -> Any:
            task = next(tasks, None)
            if task is None:
                return None
            fut = client.submit(checked_chunk, task, pure=False,
                                key=f"arm3dof-sweep-{task['token']}-{task['chunk']}")
            pending[fut.key] = task["chunk"]
            futures.append(fut)
            return fut

        first = [f for f in (submit() for _ in range(2 * n_workers)) if f is not None]
        if not first:
            return
        queue = as_completed(first, loop=client.loop)
        for fut in queue:
            chunk = pending.pop(fut.key)
            rows = fut.result()
            futures.remove(fut)
            fut.release()
            yield chunk, rows
            nxt = submit()
            if nxt is not None:
                queue.add(nxt)
    finally:
        for fut in futures:
            fut.cancel()
        if own:
            client.close()

