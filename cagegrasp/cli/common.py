"""Helpers shared by every command group of the ``cagegrasp`` command line.

The exit codes (0 holds/feasible, 1 does not hold/infeasible, 2 bad input,
3 solver or resource failure), the common arguments (a design, an object
radius or range, ``--json``), the output (JSON or a readable table) and the
validation of an output figure path. Lengths in mm, angles in degrees.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from cagegrasp.exceptions import CagegraspError, InvalidParameterError, StorageError

EXIT_OK, EXIT_NO, EXIT_INPUT, EXIT_SOLVER = 0, 1, 2, 3
EXIT_INTERRUPTED = 130  #: a sweep stopped by Ctrl-C (its finished rows are kept)


def renamed(exc: CagegraspError, flag: str) -> CagegraspError:
    """A library error that names its parameter (``out``) naming the command-line flag
    (``--out``) instead, its message and values otherwise the same; ``exc`` itself when it
    names no field (only an InvalidParameterError or a StorageError does)."""
    field = getattr(exc, "field", None)
    if not isinstance(exc, (InvalidParameterError, StorageError)) or not isinstance(field, str):
        return exc
    text = str(exc)
    if isinstance(exc, StorageError):
        new = StorageError(flag, exc.path, exc.reason)
    else:
        new = InvalidParameterError(flag, exc.value, exc.allowed)
        new.args = ((flag + text[len(field):]) if text.startswith(field) else text,)
    return new


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like Ctrl-C so that files are closed on the way out."""
PLOT_FORMATS = (".png", ".svg", ".pdf")


def add_design_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("design", help="a bundled design's name (see `cagegrasp designs`) or a TOML path")


def add_range_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--radius", type=float, metavar="MM", help="object radius (mm)")
    p.add_argument("--r-min", type=float, metavar="MM", help="smallest object radius (mm)")
    p.add_argument("--r-max", type=float, metavar="MM", help="largest object radius (mm)")


def range_from_args(args: argparse.Namespace) -> tuple[float, float]:
    """``(R_min, R_max)`` (mm) from ``--radius`` or ``--r-min``/``--r-max``."""
    from cagegrasp.kinematics.quantities import validate_range

    if args.radius is None and args.r_min is None and args.r_max is None:
        raise InvalidParameterError("--radius", None, "give --radius MM, or --r-min MM and --r-max MM")
    return validate_range(args.radius, args.r_min, args.r_max)


def add_pose_args(p: argparse.ArgumentParser) -> None:
    """``--q1 DEG --q2 DEG [--foam MM] [--max-strain X]``: a pose of the hand and its foam."""
    p.add_argument("--q1", type=float, required=True, metavar="DEG", help="joint 1 angle (deg)")
    p.add_argument("--q2", type=float, required=True, metavar="DEG", help="joint 2 angle (deg)")
    p.add_argument("--foam", type=float, metavar="MM", help="foam thickness (default: the design's)")
    p.add_argument("--max-strain", type=float, metavar="X", help="compressible fraction of the foam, in (0, 1]")


def add_exact_args(p: argparse.ArgumentParser, default_tolerance: float, what: str = "range") -> None:
    """``--exact [--tolerance MM] [--max-memory GIB] [--max-time S]``: the exact check on request."""
    p.add_argument("--exact", action="store_true", help=f"add the exact {what}")
    p.add_argument("--tolerance", type=float, metavar="MM",
                   help=f"error bound of the exact check (default {default_tolerance:g})")
    add_budget_args(p)


def add_budget_args(p: argparse.ArgumentParser) -> None:
    """``--max-memory GIB`` and ``--max-time S``: the exact check's resource budget."""
    p.add_argument("--max-memory", type=float, metavar="GIB",
                   help="memory budget of the exact check (GiB, default 2)")
    p.add_argument("--max-time", type=float, metavar="S",
                   help="time budget of the exact check (s, default 60)")


def budget_from_args(args: argparse.Namespace) -> dict:
    """``{"max_memory": bytes or None, "max_seconds": s or None}`` from the budget flags."""
    from cagegrasp.kinematics.exact.budget import GIB, MAX_BYTES, MAX_SECONDS, MIN_BYTES, MIN_SECONDS

    out = {"max_memory": None, "max_seconds": None}
    gib = getattr(args, "max_memory", None)
    if gib is not None:
        if not (math.isfinite(gib) and MIN_BYTES / GIB <= gib <= MAX_BYTES / GIB):
            raise InvalidParameterError("--max-memory", gib, f"must be a number of GiB in "
                                        f"[{MIN_BYTES / GIB:g}, {MAX_BYTES / GIB:g}]")
        out["max_memory"] = gib * GIB
    s = getattr(args, "max_time", None)
    if s is not None:
        if not (math.isfinite(s) and MIN_SECONDS <= s <= MAX_SECONDS):
            raise InvalidParameterError("--max-time", s, f"must be a number of seconds in "
                                        f"[{MIN_SECONDS:g}, {MAX_SECONDS:g}]")
        out["max_seconds"] = s
    return out
def add_executor_args(p: argparse.ArgumentParser) -> None:
    """``--jobs N | --scheduler ADDRESS`` (:mod:`cagegrasp.optimize.executor`)."""
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="a Dask LocalCluster of N single-threaded worker processes (default: in process)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on the Dask cluster at ADDRESS (default: $DASK_SCHEDULER_ADDRESS if set)")
    p.add_argument("--scheduler-timeout", type=float, default=None, metavar="S",
                   help="how long to wait for a worker on the cluster before failing (s, default 30)")


def add_json_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print the result as JSON (the contract of docs/cli.md)")


def emit(args: argparse.Namespace, payload: dict, text: str) -> None:
    """Print ``payload`` as JSON with ``--json``, else the readable ``text``."""
    if getattr(args, "json", False):
        print(json.dumps(payload, indent=2, allow_nan=False, default=_json_default))
    else:
        print(text)


def _json_default(o: Any):
    import numpy as np  # loaded already if a value is numpy's (the CLI starts without it)

    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def table(rows: list[tuple[str, str]], title: str | None = None) -> str:
    """Two aligned columns under an optional title."""
    width = max(len(k) for k, _ in rows)
    lines = [title] if title else []
    lines += [f"  {k:<{width}}  {v}" for k, v in rows]
    return "\n".join(lines)


def mm(x: float | None) -> str:
    return "-" if x is None else f"{x:.3f} mm"


def range_text(r: Sequence[float] | None) -> str:
    """An exact range ``(lo, hi]`` (mm), or 'empty'."""
    return "empty" if r is None else "(%.3f, %.3f] mm" % tuple(r)


def plot_output_path(path: str, flag: str = "--out") -> Path:
    """A figure file path: a .png, .svg or .pdf in an existing folder, else an error naming ``flag``."""
    out = Path(path)
    if out.suffix.lower() not in PLOT_FORMATS:
        raise InvalidParameterError(flag, path, "must end in .png, .svg or .pdf")
    if not out.parent.is_dir():
        raise InvalidParameterError(flag, path, f"folder {out.parent} does not exist")
    return out
