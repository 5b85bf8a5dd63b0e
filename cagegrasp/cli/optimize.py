"""The optimiser's subcommands: ``optimize`` and ``optimize2d``.

Exit codes: 0 feasible, 1 infeasible (an answer, with advice), 2 bad input,
3 solver failure (raised as :class:`~cagegrasp.exceptions.SolverError`).
The JSON contract is in docs/cli.md.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from cagegrasp.cli.common import (
    EXIT_NO,
    EXIT_OK,
    add_budget_args,
    add_design_arg,
    add_json_arg,
    add_range_args,
    budget_from_args,
    emit,
    mm,
    plot_output_path,
    range_from_args,
    table,
)
from cagegrasp.cli.objects import add_object_args
from cagegrasp.design.conditions import ALL_MARGINS, CONDITIONS, DEFAULT_CONDITION
from cagegrasp.exceptions import InvalidParameterError
from cagegrasp.tolerances import EXACT_TOLERANCE

if TYPE_CHECKING:
    import argparse

    from cagegrasp.design.hand import HandDesign
    from cagegrasp.optimize.result import Result

_EQ_HAND = {"tip": "(22)", "side": "(23)", "soft": "(24) at h_star", "soft_sound": "(whole cage)",
            "fit": "(12)-(13)"}
_EQ_PLANAR = {"side": "(16)", "soft": "(19)", "fit": "(17)"}


def _margin_rows(res, names) -> list[tuple[str, str]]:
    eq = _EQ_HAND if res.distance is None else _EQ_PLANAR
    deciding = set(CONDITIONS[res.condition]) if res.condition else set(names)
    rows = [(f"margin {k} {eq[k]}", mm(res.margins[k]) + ("" if k in deciding else "  (reported)"))
            for k in names]
    rows += [("design margin", f"{mm(res.margin)}, limited by {res.limiting}"
              + (f" ({res.condition} condition)" if res.condition else "")),
             ("active", ", ".join(res.active)),
             ("feasible", str(res.feasible)),
             ("status", f"{res.status}, {res.iterations} iterations, {res.solve_time_s * 1e3:.1f} ms")]
    if res.advice and not res.feasible:
        rows.append(("advice", res.advice))
    return rows


def write_out(folder: str, design: HandDesign, res: Result, payload: dict,
              r_range: tuple[float, float] | None = None) -> None:
    """``--out DIR``: ``result.json``, the optimised hand's URDF, its design file and ``view.html``.

    ``design`` is the hand as optimised: with the ``--max-strain`` override, if any,
    so that the saved design file reproduces the result.
    """
    from cagegrasp.exceptions import StorageError
    from cagegrasp.kinematics.urdf import hand_urdf

    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise InvalidParameterError("--out", folder, "is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "result.json").write_text(json.dumps(payload, indent=2) + "\n")
        (out / "hand.urdf").write_text(hand_urdf(design, foam=res.foam))
        design.replace(foam=res.foam).save(out / "design.toml")
        if r_range is not None:
            from cagegrasp.studies.view import answer_view

            answer_view(design, res.q1, res.q2, *r_range, out / "view.html", foam=res.foam,
                        title=f"{design.name}: the optimum for {r_range[0]:g} to {r_range[1]:g} mm")
    except OSError as exc:  # a resource failure (permissions, a full disk): exit 3
        raise StorageError("--out", folder, exc.strerror or str(exc)) from None


def cmd_optimize(args: argparse.Namespace) -> int:
    from cagegrasp.design.hand import load_design
    from cagegrasp.kinematics.exact import check_tolerance
    from cagegrasp.optimize.optimizer import optimize

    if getattr(args, "object", None) is not None:
        from cagegrasp.cli.objects import cmd_optimize_object
        return cmd_optimize_object(args)
    design = load_design(args.design)
    r_lo, r_hi = range_from_args(args)
    certify = not args.no_certify
    if args.tolerance is not None and not certify:
        raise InvalidParameterError("--tolerance", args.tolerance, "is not used with --no-certify")
    plot_path = None
    if args.plot:
        plot_path = plot_output_path(args.plot, "--plot")  # checked before the solve
    tol = EXACT_TOLERANCE if args.tolerance is None else args.tolerance
    budget = budget_from_args(args)
    if certify:
        check_tolerance(tol)  # before the solve: a bad tolerance is bad input, not a late failure
    elif any(v is not None for v in budget.values()):
        raise InvalidParameterError("--max-memory/--max-time", "given",
                                    "is not used with --no-certify")
    res = optimize(design, r_min=r_lo, r_max=r_hi, foam=args.foam, foam_bounds=args.foam_bounds,
                   max_strain=args.max_strain, condition=args.condition, certify=certify,
                   tolerance=tol, **budget)
    optimised = design if args.max_strain is None else design.replace(max_strain=args.max_strain)
    payload = res.to_json()
    if args.out:
        write_out(args.out, optimised, res, payload, (r_lo, r_hi))
    rows = [("design", design.name),
            ("object radius", f"{r_lo:g} mm" if r_lo == r_hi else f"{r_lo:g} to {r_hi:g} mm"),
            ("pose", f"q1 = {res.q1:.4f} deg, q2 = {res.q2:.4f} deg"),
            ("foam", f"{res.foam:.4f} mm")] + _margin_rows(res, ALL_MARGINS)
    if res.cuts:
        rows.append(("cuts", f"{len(res.cuts)} (exact-check witnesses the answer respects)"))
    if certify:
        c = payload["certified"]
        gr = c.get("grasp_range")
        rows.append(("requested range", f"[{r_lo:g}, {r_hi:g}] mm"))
        rows.append(("certified range", "empty" if gr is None else
                     f"({gr[0]:.3f}, {gr[1]:.3f}] mm +- {c['bound']:.3f} mm (exact check, "
                     f"tolerance {c['tolerance']:g} mm)"))
        rows.append(("certified verdict", str(c.get("verdict"))))
    if args.out:
        rows.append(("written", f"{args.out}/result.json, hand.urdf, design.toml, view.html"))
    if plot_path is not None:
        from cagegrasp.studies.figures_maps import plot_result

        plot_result(optimised, res, plot_path)
        rows.append(("plot", str(plot_path)))
    emit(args, payload, table(rows, "cagegrasp optimize: the pose and foam with the widest margin"))
    return EXIT_OK if res.feasible else EXIT_NO


def cmd_optimize2d(args: argparse.Namespace) -> int:
    from cagegrasp.optimize.planar import PLANAR_MARGINS, optimize_planar

    r_lo, r_hi = range_from_args(args)
    res = optimize_planar(args.r_rigid, r_min=r_lo, r_max=r_hi, foam_bounds=args.foam_bounds)
    rows = [("robots", f"r_rigid {args.r_rigid:g} mm, equilateral"),
            ("object radius", f"{r_lo:g} mm" if r_lo == r_hi else f"{r_lo:g} to {r_hi:g} mm"),
            ("distance", f"{res.distance:.4f} mm"),
            ("foam", f"{res.foam:.4f} mm (r_soft {args.r_rigid + res.foam:g} mm)")]
    emit(args, res.to_json(), table(rows + _margin_rows(res, PLANAR_MARGINS),
                                    "cagegrasp optimize2d: condition (21), three disc robots"))
    return EXIT_OK if res.feasible else EXIT_NO


def register(sub: argparse._SubParsersAction) -> None:
    """Add the optimiser's subcommands to the ``cagegrasp`` parser."""
    p = sub.add_parser("optimize", help="the pose and foam that maximise the design margin")
    add_design_arg(p)
    add_range_args(p)
    foam = p.add_mutually_exclusive_group()
    foam.add_argument("--foam", type=float, metavar="MM", help="fix the foam thickness (mm)")
    foam.add_argument("--foam-bounds", type=float, nargs=2, metavar=("MIN", "MAX"),
                      help="foam range to choose from (mm; default: the design's)")
    p.add_argument("--max-strain", type=float, metavar="X", help="compressible fraction of the foam, in (0, 1]")
    p.add_argument("--out", metavar="DIR", help="write result.json, hand.urdf, design.toml and view.html (3-D) there")
    p.add_argument("--condition", choices=tuple(CONDITIONS), default=DEFAULT_CONDITION,
                   help="the soft condition to maximise: sound (default: soft_sound, over the whole "
                        "cage) or paper ((24) at h_star)")
    cert = p.add_mutually_exclusive_group()
    cert.add_argument("--no-certify", action="store_true",
                      help="skip the exact check at the answer (then feasible is not certified)")
    cert.add_argument("--certify", action="store_true",
                      help="run the exact check at the answer (the default; kept for scripts)")
    p.add_argument("--plot", metavar="FILE", help="write the margin map with the optimum (.png, .svg, .pdf)")
    p.add_argument("--tolerance", type=float, metavar="MM",
                   help=f"error bound of the exact check (default {EXACT_TOLERANCE:g})")
    add_budget_args(p)
    add_object_args(p, multiple=True)
    add_json_arg(p)
    p.set_defaults(func=cmd_optimize)

    p = sub.add_parser("optimize2d", help="the equilateral distance and foam for condition (21)")
    p.add_argument("--r-rigid", type=float, required=True, metavar="MM", help="rigid radius of each robot (mm)")
    add_range_args(p)
    p.add_argument("--foam-bounds", type=float, nargs=2, metavar=("MIN", "MAX"),
                   help="foam range (mm; default 0 to r_rigid)")
    add_json_arg(p)
    p.set_defaults(func=cmd_optimize2d)
