"""The ``arm3dof`` command line: a thin layer over the Python API; only this package prints.

One module per command (:mod:`.run` for run and compare, :mod:`.tune`, :mod:`.sweep`,
:mod:`.certify`, :mod:`.check`, :mod:`.report`, :mod:`.robots` for robots and controllers);
:mod:`.common` holds the shared arguments, built from the registries, and :mod:`.tables` the printed
tables. Exit codes: 0 ok, 1 a check failed, 2 usage error, 3 input error (bad robot,
URDF, gains, scenario, option), 4 a simulation diverged, 130 interrupted (Ctrl-C), 143 and
129 terminated (SIGTERM, SIGHUP: ended as Ctrl-C ends a command, its partial output gone).

Start-up is light: this module imports the standard library only, and :func:`main` imports
the module of the one command asked for (the others are listed by name and help, from
:data:`COMMANDS`), so ``arm3dof --help`` and ``--version`` load neither NumPy nor
Pinocchio, and a Ctrl-C while a command's modules load is the ``interrupted`` line.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import threading
from collections.abc import Iterator, Sequence

from ..exceptions import Arm3dofError
from ..version import __version__

__all__ = ["COMMANDS", "get_parser", "main"]

#: The commands in listing order: (module of :mod:`arm3dof.cli`, its function that adds the
#: subparsers, {command: one-line help}). The help is what ``arm3dof --help`` lists without
#: importing the module; the module's own parser says the same (tests/test_startup.py).
COMMANDS: tuple[tuple[str, str, dict[str, str]], ...] = (
    ("run", "add_parsers", {
        "run": "simulate a scenario and write its results",
        "compare": "run several controllers side by side, beside the thesis's figures"}),
    ("tune", "add_parser", {
        "tune": "tune a controller's gains by particle swarm optimisation (PSO)"}),
    ("check", "add_parser", {"check": "cross-check Pinocchio against the closed-form model"}),
    ("certify", "add_parser", {
        "certify": "check a sliding-mode law's gains against the stability theory"}),
    ("sweep", "add_parser", {
        "sweep": "Monte-Carlo robustness sweep: uncertain plants, every controller"}),
    ("identify", "add_parser", {
        "identify": "identify the arm's dynamic model from a run or a recorded CSV",
        "excite": "write an excitation scenario for identification"}),
    ("export", "add_parser", {"export": "export a controller as a self-contained C99 library"}),
    ("realtime", "add_parser", {
        "realtime": "rehearse an exported controller in a fixed-rate real-time loop"}),
    ("app", "add_parser", {
        "app": "serve an interactive page: drag a gain, see the arm re-simulate"}),
    ("report", "add_parser", {"report": "write report.html for a run directory"}),
    ("robots", "add_parsers", {
        "robots": "list the robots --robot accepts",
        "controllers": "list the controllers --controller accepts"}),
)


def _build_parser(full: set[str] | None) -> argparse.ArgumentParser:
    """The parser; the commands in ``full`` (None: all) with their arguments (their modules
    imported), the others by name and help only."""
    parser = argparse.ArgumentParser(
        prog="arm3dof",
        description="Model a robot arm from its URDF, drive it with PID, sliding-mode, "
                    "super-twisting or your own controller, tune the gains by PSO, and see "
                    "the result.",
    )
    parser.add_argument("--version", action="version", version=f"arm3dof {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module, adder, helps in COMMANDS:
        if full is None or full & helps.keys():
            getattr(importlib.import_module(f"{__name__}.{module}"), adder)(sub)
        else:
            for name, text in helps.items():
                sub.add_parser(name, help=text)
    return parser


def get_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``arm3dof`` command (every command's arguments)."""
    return _build_parser(None)


def _command_in(argv: Sequence[str]) -> str | None:
    """The command word of ``argv``: the first argument that is not an option (the
    top-level options take no value)."""
    for i, word in enumerate(argv):
        if word == "--":
            return argv[i + 1] if i + 1 < len(argv) else None
        if not word.startswith("-"):
            return word
    return None


def _log_handler(verbose: bool):
    """A handler printing log records as the command's other messages: ``arm3dof: warning:
    …`` (with ``-v``, the logger's name too: ``arm3dof: info (arm3dof.studies.pso): …``)."""
    import logging

    class Formatter(logging.Formatter):
        def format(self, record: logging.LogRecord) -> str:
            text = super().format(record)
            where = f" ({record.name})" if verbose else ""
            return f"arm3dof: {record.levelname.lower()}{where}: {text}"

    handler = logging.StreamHandler()
    handler.setFormatter(Formatter())
    return handler


def _plugin_specs(args: argparse.Namespace) -> str:
    """The ``FILE.py:Class`` / ``module:Class`` controllers a command was given."""
    given: list[str] = []
    for key in ("controller", "controllers", "load"):
        value = getattr(args, key, None)
        for spec in [value] if isinstance(value, str) else (value or ()):
            if isinstance(spec, str) and ":" in spec:
                given.append(spec)
    return ", ".join(given)


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP received: a command ends as on Ctrl-C (its staging directory and
    lock removed, its children ended), with exit code 128 + the signal's number."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


@contextlib.contextmanager
def _terminate_as_interrupt() -> Iterator[None]:
    """SIGTERM and SIGHUP raise :class:`Terminated` while a command runs (main thread
    only; the previous handlers are put back after)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        raise Terminated(signum)

    previous = {sig: signal.signal(sig, handler)
                for sig in (getattr(signal, n, None) for n in ("SIGTERM", "SIGHUP")) if sig}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: parse ``argv``, run the command, map errors to exit codes."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        with _terminate_as_interrupt():
            return _main(argv)
    except Arm3dofError as exc:  # one line, whatever a path or value in it holds
        if "-v" in argv or "--verbose" in argv:  # the cause (a plug-in's own traceback)
            import traceback

            traceback.print_exception(exc)
        text = str(exc).replace("\r", "\\r").replace("\n", "\\n")
        print(f"arm3dof: error: {text}", file=sys.stderr)
        return exc.exit_code
    except Terminated as exc:
        print(f"arm3dof: terminated ({signal.Signals(exc.signum).name})", file=sys.stderr)
        return 128 + exc.signum
    except KeyboardInterrupt:
        print("arm3dof: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `arm3dof compare step | head`
        sys.stderr.close()
        return 0
    except OSError as exc:  # a file the checks did not foresee: still one line
        where = f" {exc.filename}" if exc.filename else ""
        print(f"arm3dof: error: cannot access{where}: {exc.strerror or exc}", file=sys.stderr)
        return 3
    except MemoryError:
        print("arm3dof: error: out of memory (fewer samples, particles or states, or a "
              "shorter run)", file=sys.stderr)
        return 3


def _main(argv: list[str]) -> int:
    command = _command_in(argv)
    parser = _build_parser({command} if command else set())
    args = parser.parse_args(argv)  # usage errors, --help, --version: SystemExit, as argparse
    args.argv = argv
    # arm3dof draws on matplotlib's Agg canvas directly and never reads the backend setting;
    # a value matplotlib does not know (MPLBACKEND=nonsense) would make its import fail
    os.environ.pop("MPLBACKEND", None)
    import logging

    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        handlers=[_log_handler(args.verbose)])
    # NumPy's RuntimeWarnings (a diverging batch overflows, by design: it is detected and
    # reported) and Matplotlib's UserWarnings are not the user's business: shown with -v
    logging.captureWarnings(True)
    logging.getLogger("py.warnings").setLevel(logging.WARNING if args.verbose
                                              else logging.ERROR)
    try:
        return int(args.func(args))
    except (Exception, KeyboardInterrupt):
        raise
    except BaseException as exc:  # noqa: BLE001 - SystemExit & co. from a user's plug-in
        # arm3dof's own code never exits from inside a command: this came from code it
        # loaded (a plug-in calling sys.exit() at import or in its law). Ending silently,
        # with that code's status (often 0), would look like success.
        specs = _plugin_specs(args)
        what = (f"{type(exc).__name__}({exc})" if str(exc) else type(exc).__name__)
        origin = f"the controller {specs}" if specs else "code arm3dof loaded"
        print(f"arm3dof: error: {origin} raised {what} (a plug-in must raise an exception, "
              f"not exit); the command stopped", file=sys.stderr)
        return 3
