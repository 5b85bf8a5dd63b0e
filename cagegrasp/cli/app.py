"""The ``cagegrasp`` parser and entry point.

``main(argv=None)`` runs one command and returns its exit code (tests call it
directly). Each command group is a module of this package with a
``register(sub)`` function that adds its subcommands; :data:`COMMAND_GROUPS` is
the one list of them: a new group is one new module and one line there.

Exit codes: 0 the condition holds / the request is feasible; 1 it does not
hold / is infeasible; 2 bad input (the message names the field, the value and
what is allowed; never a traceback); 3 a solver or a resource failed (memory,
time budget, a full disk, I/O); 130 interrupted by Ctrl-C and 143 stopped by
SIGTERM (one line; files are closed on the way out: a sweep keeps its rows); 141
(128 + SIGPIPE) without a word when the reader of the output went away
(``cagegrasp designs | head -1``). Usage errors are one line with a pointer to
``--help``; :func:`main` turns every failure into its code (:func:`exit_code`).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys

from cagegrasp import __version__
from cagegrasp.cli import codesign, core, objects, optimize, simulate, studies, view
from cagegrasp.cli.common import EXIT_INPUT, EXIT_INTERRUPTED, EXIT_SOLVER, Terminated, renamed
from cagegrasp.exceptions import CagegraspError, InvalidParameterError, SolverError, StorageError

EXIT_TERMINATED = 143  #: stopped by SIGTERM (128 + 15)
EXIT_BROKEN_PIPE = 141  #: the output's reader went away (128 + SIGPIPE), as a shell pipeline expects

#: the command groups, in the order of ``cagegrasp --help``
COMMAND_GROUPS = (
    core.register,      # check, check2d, paper, designs
    optimize.register,  # optimize, optimize2d
    studies.register,   # plot, sweep, export-urdf
    simulate.register,  # simulate (MuJoCo, the sim extra)
    codesign.register,  # codesign
    view.register,      # view (3-D: HTML or .glb)
    objects.register,   # object
)


class _Parser(argparse.ArgumentParser):
    """argparse whose usage errors are one line with a pointer to ``--help`` (exit 2)."""

    def error(self, message: str):
        one = " ".join(str(message).split())
        self.exit(EXIT_INPUT, f"{self.prog}: error: {one} (see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="cagegrasp", description="Caging-based grasping with rigid "
                     "and soft parts (Maeda et al. 2012): conditions, optimiser, "
                     "exact check. Lengths in mm, angles in degrees.")
    parser.add_argument("--version", action="version", version=f"cagegrasp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True,
                                parser_class=_Parser)
    for register in COMMAND_GROUPS:
        register(sub)
    return parser


def exit_code(exc: BaseException) -> int:
    """The exit code of a failure: 2 bad input, 3 solver or resource failure (module docstring).

    Project errors by their class (:mod:`cagegrasp.exceptions`); the operating
    system's (``OSError``: I/O, a full disk; ``MemoryError``) are resource
    failures; an encoding error is bad input (a file or an argument that is not
    UTF-8).
    """
    if isinstance(exc, (SolverError, StorageError, MemoryError, OSError)):
        return EXIT_SOLVER
    return EXIT_INPUT


def _describe(exc: BaseException) -> str:
    if isinstance(exc, SolverError):
        return f"solver failure: {exc}"
    if isinstance(exc, CagegraspError):
        return f"error: {exc}"
    if isinstance(exc, MemoryError):
        return "resource failure: out of memory"
    if isinstance(exc, OSError):
        where = f" ({exc.filename!r})" if getattr(exc, "filename", None) else ""
        return f"I/O error{where}: {exc.strerror or exc}"
    if isinstance(exc, UnicodeError):
        return f"error: text that is not valid UTF-8 or cannot be printed: {exc}"
    return f"internal error: {type(exc).__name__}: {exc} (a bug: please report the command)"


_SEEN: list = []  #: the signals received while a command runs


def _stopped() -> bool:
    """Whether a signal arrived (the executor's flag, if the executor was ever imported)."""
    ex = sys.modules.get("cagegrasp.optimize.executor")
    return bool(_SEEN) or (ex is not None and ex.STOP.is_set())


def _on_signal(signum, frame):
    """Ctrl-C and SIGTERM: remember it (a solver may swallow the exception) and raise."""
    from cagegrasp.optimize.executor import STOP

    _SEEN.append(signum)
    STOP.set()
    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def _reset() -> None:
    _SEEN.clear()
    ex = sys.modules.get("cagegrasp.optimize.executor")
    if ex is not None:
        ex.STOP.clear()


def _flags(parser: argparse.ArgumentParser, command: str) -> dict[str, str]:
    """The command's option flags by argparse destination (``max_iter`` -> ``--max-iter``)."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction) and command in action.choices:
            return {a.dest: max(a.option_strings, key=len)
                    for a in action.choices[command]._actions if a.option_strings}
    return {}


def _same(a, b) -> bool:
    try:
        return bool(a == b) or (isinstance(a, float) and isinstance(b, float) and a != a and b != b)
    except Exception:  # noqa: BLE001 - values that do not compare are not the same
        return False


def _in_flags(exc: BaseException, parser: argparse.ArgumentParser, args: argparse.Namespace) -> BaseException:
    """A library error that names an argument (``max_iter``) re-named by its flag (``--max-iter``).

    The library names its own arguments; on the command line the user typed a
    flag, so the message names the flag -- when the value is the flag's (a
    design file's ``max_strain`` stays ``max_strain``). A field of several
    arguments (``r_min/r_max``) is re-named when each is one of the command's flags.
    """
    field = getattr(exc, "field", None)
    if not isinstance(exc, (InvalidParameterError, StorageError)) or not isinstance(field, str):
        return exc
    flags = _flags(parser, args.command)
    parts = field.split("/")
    if len(parts) > 1:
        if not all(p in flags for p in parts) or not str(exc).startswith(field):
            return exc
        return renamed(exc, "/".join(flags[p] for p in parts))
    flag = flags.get(field)
    given = getattr(args, field, None)
    if flag is None or not str(exc).startswith(field) or given is None:
        return exc
    # a str (or the strings of a repeated flag): a spec the library parsed
    spec = isinstance(given, str) or (isinstance(given, list) and all(isinstance(g, str) for g in given))
    if not spec and not _same(given, getattr(exc, "value", getattr(exc, "path", None))):
        return exc
    return renamed(exc, flag)


def _broken_pipe() -> int:
    """The exit of a command whose output's reader went away (``... | head -1``): quietly.

    As the Python documentation advises for SIGPIPE: the standard output is pointed at
    the null device, so that the interpreter's own flush at exit cannot fail again (and
    print a traceback); the code is the shell's for a process killed by SIGPIPE."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # no file descriptor (a replaced sys.stdout): nothing to redirect
        pass
    finally:
        os.close(devnull)
    return EXIT_BROKEN_PIPE


def main(argv: list[str] | None = None, *, reraise: bool = False) -> int:
    """Run the CLI; returns the exit code (0, 1, 2 or 3; see the module docstring).

    The one wrapper of every command: a project error (:mod:`cagegrasp.exceptions`),
    an I/O or memory failure and an encoding error become their exit code
    (:func:`exit_code`) and one line on stderr that names the command and the
    field. Any other exception is a bug: one line and exit 3, or, with
    ``reraise`` (the tests), the exception itself.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        sys.stdout.flush()
    except BrokenPipeError:  # --help | head -1
        return _broken_pipe()
    except SystemExit as exc:  # argparse: --help, --version (0) or a usage error (2)
        try:
            sys.stdout.flush()
        except BrokenPipeError:
            return _broken_pipe()
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else EXIT_INPUT)
    previous = {}
    try:  # SIGTERM stops a command the way Ctrl-C does (files closed, one line, its code)
        for sig in (signal.SIGINT, signal.SIGTERM):
            if signal.getsignal(sig) in (signal.default_int_handler, signal.SIG_DFL):
                previous[sig] = signal.signal(sig, _on_signal)
    except ValueError:  # not the main thread: leave the signals alone
        previous = {}
    _reset()
    try:
        code = int(args.func(args))
        sys.stdout.flush()  # a reader that went away is told here, not at the interpreter's exit
        if not _stopped():
            return code
        raise KeyboardInterrupt  # swallowed by a solver on the way: the answer is not whole
    except BrokenPipeError:
        return _broken_pipe()
    except (CagegraspError, OSError, MemoryError, UnicodeError) as exc:
        exc = _in_flags(exc, parser, args)
        code, line = exit_code(exc), _describe(exc)
    except KeyboardInterrupt as exc:
        term = isinstance(exc, Terminated) or signal.SIGTERM in _SEEN
        code = EXIT_TERMINATED if term else EXIT_INTERRUPTED
        line = ("terminated (SIGTERM)" if term else "interrupted (Ctrl-C)") + "; nothing more written"
    except Exception as exc:  # noqa: BLE001 - the last line of defence (module docstring)
        if reraise:
            raise
        code, line = EXIT_SOLVER, _describe(exc)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        _reset()
    print(f"cagegrasp {args.command}: {' '.join(line.split())}", file=sys.stderr)
    return code
