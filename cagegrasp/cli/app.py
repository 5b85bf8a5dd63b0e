"""The ``cagegrasp`` parser and entry point.

``main(argv=None)`` runs one command and returns its exit code (tests call it
directly). Each command group is a module of this package with a
``register(sub)`` function that adds its subcommands; :data:`COMMAND_GROUPS` is
the one list of them: a new group is one new module and one line there.

Exit codes: 0 the condition holds / the request is feasible; 1 it does not
hold / is infeasible; 2 bad input (the message names the field, the value and
what is allowed; never a traceback); 3 a solver failed.
"""

from __future__ import annotations

import argparse
import sys

from cagegrasp import __version__
from cagegrasp.cli import codesign, core, optimize, studies
from cagegrasp.cli.common import EXIT_INPUT, EXIT_SOLVER
from cagegrasp.exceptions import CagegraspError, InputError, SolverError

#: the command groups, in the order of ``cagegrasp --help``
COMMAND_GROUPS = (
    core.register,      # check, check2d, paper, designs
    optimize.register,  # optimize, optimize2d
    studies.register,   # plot, sweep, export-urdf
    codesign.register,  # codesign
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cagegrasp", description="Caging-based grasping with rigid "
                                     "and soft parts (Maeda et al. 2012): conditions, optimiser, "
                                     "exact check. Lengths in mm, angles in degrees.")
    parser.add_argument("--version", action="version", version=f"cagegrasp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for register in COMMAND_GROUPS:
        register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit code (0, 1, 2 or 3; see the module docstring)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0)
    try:
        return int(args.func(args))
    except InputError as exc:
        print(f"cagegrasp {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except SolverError as exc:
        print(f"cagegrasp {args.command}: solver failure: {exc}", file=sys.stderr)
        return EXIT_SOLVER
    except CagegraspError as exc:
        print(f"cagegrasp {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
