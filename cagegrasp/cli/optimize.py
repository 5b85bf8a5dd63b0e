"""The optimiser's subcommands: ``optimize`` and ``optimize2d``.

Exit codes: 0 feasible, 1 infeasible (an answer, with advice), 2 bad input,
3 solver failure (raised as :class:`~cagegrasp.exceptions.SolverError`).
The JSON contract is in the README.
"""

from __future__ import annotations

import json
from pathlib import Path

from cagegrasp.cli.common import (EXIT_NO, EXIT_OK, add_design_arg, add_json_arg, add_range_args,
                                  emit, mm, plot_output_path, range_from_args, table)
from cagegrasp.exceptions import InvalidParameterError


def _margin_rows(res, names) -> list[tuple[str, str]]:
    eq = {"tip": "(22)", "side": "(23)" if res.distance is None else "(16)",
          "soft": "(24)" if res.distance is None else "(19)",
          "fit": "(12)-(13)" if res.distance is None else "(17)"}
    rows = [(f"margin {k} {eq[k]}", mm(res.margins[k])) for k in names]
    rows += [("design margin", f"{mm(res.margin)}, limited by {res.limiting}"),
             ("active", ", ".join(res.active)),
             ("feasible", str(res.feasible)),
             ("status", f"{res.status}, {res.iterations} iterations, {res.solve_time_s * 1e3:.1f} ms")]
    if res.advice and not res.feasible:
        rows.append(("advice", res.advice))
    return rows


def certify(design, res, tolerance) -> dict:
    """The exact check at the optimum (:func:`~cagegrasp.kinematics.exact.exact_grasp_range`)."""
    from cagegrasp.kinematics.exact import exact_grasp_range

    tol = 0.25 if tolerance is None else tolerance
    out = exact_grasp_range(design, res.q1, res.q2, res.foam, None, tolerance=tol)
    return out.to_json(res.r_min, res.r_max)


def write_out(folder: str, design, res, payload: dict) -> None:
    """``--out DIR``: ``result.json``, the optimised hand's URDF and its design file."""
    from cagegrasp.kinematics.urdf import hand_urdf

    out = Path(folder)
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "result.json").write_text(json.dumps(payload, indent=2) + "\n")
        (out / "hand.urdf").write_text(hand_urdf(design, foam=res.foam))
        design.replace(foam=res.foam).save(out / "design.toml")
    except OSError as exc:
        raise InvalidParameterError("--out", folder, f"cannot be written: {exc.strerror}") from None


def cmd_optimize(args) -> int:
    from cagegrasp.design.hand import load_design
    from cagegrasp.optimize.optimizer import optimize

    design = load_design(args.design)
    r_lo, r_hi = range_from_args(args)
    if args.tolerance is not None and not args.certify:
        raise InvalidParameterError("--tolerance", args.tolerance, "is only used with --certify")
    plot_path = None
    if args.plot:
        plot_path = plot_output_path(args.plot, "--plot")  # checked before the solve
    res = optimize(design, r_min=r_lo, r_max=r_hi, foam=args.foam, foam_bounds=args.foam_bounds,
                   max_strain=args.max_strain)
    payload = res.to_json()
    if args.certify:
        payload["certified"] = certify(design.replace(max_strain=args.max_strain)
                                       if args.max_strain is not None else design, res, args.tolerance)
    if args.out:
        write_out(args.out, design, res, payload)
    rows = [("design", design.name),
            ("object radius", f"{r_lo:g} mm" if r_lo == r_hi else f"{r_lo:g} to {r_hi:g} mm"),
            ("pose", f"q1 = {res.q1:.4f} deg, q2 = {res.q2:.4f} deg"),
            ("foam", f"{res.foam:.4f} mm")] + _margin_rows(res, ("tip", "side", "soft", "fit"))
    if args.certify:
        c = payload["certified"]
        gr = c.get("grasp_range")
        rows.append(("requested range", f"[{r_lo:g}, {r_hi:g}] mm"))
        rows.append(("certified range", "empty" if gr is None else
                     f"({gr[0]:.3f}, {gr[1]:.3f}] mm +- {c['bound']:.3f} mm (exact check)"))
        rows.append(("certified verdict", str(c.get("verdict"))))
    if args.out:
        rows.append(("written", f"{args.out}/result.json, hand.urdf, design.toml"))
    if plot_path is not None:
        from cagegrasp.figures_maps import plot_result

        ms = design if args.max_strain is None else design.replace(max_strain=args.max_strain)
        plot_result(ms, res, plot_path)
        rows.append(("plot", str(plot_path)))
    emit(args, payload, table(rows, "cagegrasp optimize: the pose and foam with the widest margin"))
    return EXIT_OK if res.feasible else EXIT_NO


def cmd_optimize2d(args) -> int:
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


def register(sub) -> None:
    """Add the optimiser's subcommands to the ``cagegrasp`` parser."""
    p = sub.add_parser("optimize", help="the pose and foam that maximise the design margin")
    add_design_arg(p)
    add_range_args(p)
    foam = p.add_mutually_exclusive_group()
    foam.add_argument("--foam", type=float, metavar="MM", help="fix the foam thickness (mm)")
    foam.add_argument("--foam-bounds", type=float, nargs=2, metavar=("MIN", "MAX"),
                      help="foam range to choose from (mm; default: the design's)")
    p.add_argument("--max-strain", type=float, metavar="X", help="compressible fraction of the foam, in (0, 1]")
    p.add_argument("--out", metavar="DIR", help="write result.json, hand.urdf and design.toml there")
    p.add_argument("--certify", action="store_true", help="add the exact grasp range at the optimum")
    p.add_argument("--plot", metavar="FILE", help="write the margin map with the optimum (.png, .svg, .pdf)")
    p.add_argument("--tolerance", type=float, metavar="MM", help="error bound of --certify (default 0.25)")
    add_json_arg(p)
    p.set_defaults(func=cmd_optimize)

    p = sub.add_parser("optimize2d", help="the equilateral distance and foam for condition (21)")
    p.add_argument("--r-rigid", type=float, required=True, metavar="MM", help="rigid radius of each robot (mm)")
    add_range_args(p)
    p.add_argument("--foam-bounds", type=float, nargs=2, metavar=("MIN", "MAX"),
                   help="foam range (mm; default 0 to r_rigid)")
    add_json_arg(p)
    p.set_defaults(func=cmd_optimize2d)
