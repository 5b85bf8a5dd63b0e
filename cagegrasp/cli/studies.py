"""The design studies' subcommands: ``plot``, ``sweep`` and ``export-urdf``.

Thin wrappers over the studies layer (:mod:`cagegrasp.studies.figures`,
:mod:`cagegrasp.studies.sweep`, :mod:`cagegrasp.studies.export`). Exit codes and error
reporting as in :mod:`cagegrasp.cli.common` (an
:class:`~cagegrasp.exceptions.InputError` is exit 2 with a one-line message
naming the field). Lengths in mm, angles in deg.
"""

from __future__ import annotations

import math
import sys
from typing import TYPE_CHECKING

from cagegrasp.cli.common import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    Terminated,
    add_design_arg,
    add_executor_args,
    add_json_arg,
    add_range_args,
    emit,
    plot_output_path,
    range_from_args,
    renamed,
    table,
)
from cagegrasp.cli.objects import add_object_args
from cagegrasp.design.conditions import CONDITIONS, DEFAULT_CONDITION
from cagegrasp.exceptions import InvalidParameterError
from cagegrasp.tolerances import EXACT_TOLERANCE

if TYPE_CHECKING:
    import argparse

PLOT_KINDS = ("section", "finger", "hand", "map")
DPI_RANGE = (10.0, 1200.0)  #: resolutions --dpi accepts (dots per inch)

# ----------------------------------------------------------------- plot
def cmd_plot(args: argparse.Namespace) -> int:
    from cagegrasp.design.hand import load_design

    if args.kind not in PLOT_KINDS:
        raise InvalidParameterError("--kind", args.kind, f"must be one of {', '.join(PLOT_KINDS)}")
    out = plot_output_path(args.out)
    lo_dpi, hi_dpi = DPI_RANGE
    if not (math.isfinite(args.dpi) and lo_dpi <= args.dpi <= hi_dpi):
        raise InvalidParameterError("--dpi", args.dpi, f"must be a resolution in [{lo_dpi:g}, {hi_dpi:g}] "
                                    "dots per inch")
    design = load_design(args.design)
    obj = None
    if getattr(args, "object", None) is not None:   # the object's sphere (docs/objects.md)
        from cagegrasp.cli.objects import objects_from_args
        from cagegrasp.optimize.objects import prepare_object
        obj, ins = prepare_object(objects_from_args(args)[0])
        lo = hi = ins.best.certain
    else:
        lo, hi = range_from_args(args)
    common = dict(r_min=lo, r_max=hi, foam=args.foam, max_strain=args.max_strain)
    extra, said = {}, ""
    if args.kind == "map":
        from cagegrasp.studies.figures_maps import margin_map, margin_map_figure, optimum

        mmap = margin_map(design, condition=args.condition, **common)
        mark = optimum(design, mmap)
        fig = margin_map_figure(design, pose=(args.q1, args.q2), mmap=mmap, mark=mark)
        extra = {"optimum": mark.to_json()}
        said = f" ({mark.note})" if mark.note else ""
    else:
        from cagegrasp.studies.figures import finger_figure, section_figure
        from cagegrasp.studies.figures_hand import hand_figure

        make = {"section": section_figure, "finger": finger_figure, "hand": hand_figure}[args.kind]
        fig = make(design, args.q1, args.q2, **common)
    if obj is not None:
        from cagegrasp.cli.objects import draw_placement
        extra.update(draw_placement(fig, args, design, obj, ins))
    fig.savefig(out, dpi=args.dpi)
    emit(args, {"out": str(out), "kind": args.kind, **extra},
         f"cagegrasp plot: wrote the {args.kind} figure of {design.name} to {out}{said}")
    return EXIT_OK


# ----------------------------------------------------------------- export-urdf
def cmd_export(args: argparse.Namespace) -> int:
    from cagegrasp.design.hand import load_design
    from cagegrasp.studies.export import export_urdf

    design = load_design(args.design)
    res = export_urdf(design, args.out, foam=args.foam, q1=args.q1, q2=args.q2)
    payload = {"urdf": str(res.urdf), "srdf": None if res.srdf is None else str(res.srdf),
               "foam": res.foam, "pose": None if res.pose is None else list(res.pose)}
    rows = [("design", design.name), ("urdf", str(res.urdf)),
            ("foam", f"{res.foam:g} mm (soft cylinders of radius {design.soft_radius(res.foam):g} mm)"),
            ("joint limits", f"q1 {design.q1_limits[0]:g} to {design.q1_limits[1]:g} deg, "
                             f"q2 {design.q2_limits[0]:g} to {design.q2_limits[1]:g} deg")]
    if res.pose:
        rows.append(("grasp pose", f"q1 = {res.pose[0]:g} deg, q2 = {res.pose[1]:g} deg, "
                                   f"group state 'grasp' in {res.srdf}"))
    emit(args, payload, table(rows, "cagegrasp export-urdf"))
    return EXIT_OK


# ----------------------------------------------------------------- sweep
def cmd_sweep(args: argparse.Namespace) -> int:
    from cagegrasp.design.hand import load_design
    from cagegrasp.studies.sweep import fixed_foams, foam_pairs, make_cases, parse_spec, run_sweep

    design = load_design(args.design)
    spec = lambda flag, value: None if value is None else parse_spec(flag, value)  # noqa: E731
    if args.foam is not None:
        if args.foam_min is not None or args.foam_max is not None:
            raise InvalidParameterError("--foam", args.foam, "give --foam or --foam-min/--foam-max, not both")
        foams = fixed_foams(spec("--foam", args.foam))
    else:
        foams = foam_pairs(spec("--foam-min", args.foam_min) or (design.foam_bounds[0],),
                           spec("--foam-max", args.foam_max) or (design.foam_bounds[1],))
    objects = None
    radius = spec("--radius", args.radius)
    if args.object:  # one case per object at its certain inscribed radius (docs/objects.md)
        from cagegrasp.cli.objects import objects_from_args
        from cagegrasp.optimize.objects import prepare_object
        from cagegrasp.studies.sweep import object_radii

        prepared = [prepare_object(o) for o in objects_from_args(args)]
        try:
            radius, objects = object_radii(prepared), [o for o, _ in prepared]
        except InvalidParameterError as exc:  # the library's ``objects`` are --object's
            raise renamed(exc, "--object") from None
    cases = make_cases(radius, spec("--r-min", args.r_min),
                       spec("--r-max", args.r_max), foams,
                       spec("--max-strain", args.max_strain) or (design.max_strain,))
    progress = sys.stderr.isatty() and not args.json
    try:
        s = run_sweep(design, cases, args.out, jobs=args.jobs, scheduler=args.scheduler,
                      exact=args.exact, tolerance=args.tolerance, progress=progress,
                      condition=args.condition, scheduler_timeout=args.scheduler_timeout,
                      objects=objects)
    except KeyboardInterrupt as exc:
        if isinstance(exc, Terminated):  # SIGTERM: exit 143 (cagegrasp.cli.app)
            raise
        print(f"cagegrasp sweep: interrupted; every finished row is in {args.out}; run the same "
              "command again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    prov = s.provenance or {}
    rows = [("design", f"{design.name} (sha256 {prov.get('design_sha256', '?')[:12]})"),
            ("configuration", f"condition {prov.get('condition')}, tolerance "
                              f"{prov.get('tolerance')}, exact {prov.get('exact')}"),
            ("cases", str(s.cases)),
            ("already in the file", str(s.skipped)), ("written", str(s.written)),
            ("feasible (written)", str(s.feasible)), ("time", f"{s.seconds:.1f} s"),
            ("output", s.out)]
    emit(args, s.to_json(), table(rows, "cagegrasp sweep"))
    return EXIT_OK


# ----------------------------------------------------------------- parser
def _pose_args(p, required: bool) -> None:
    p.add_argument("--q1", type=float, required=required, metavar="DEG", help="joint 1 angle (deg)")
    p.add_argument("--q2", type=float, required=required, metavar="DEG", help="joint 2 angle (deg)")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the design-study subcommands to the ``cagegrasp`` parser."""
    p = sub.add_parser("plot", help="draw the hand, its section, a finger or the margin map")
    add_design_arg(p)
    _pose_args(p, required=True)
    add_range_args(p)
    p.add_argument("--kind", required=True, metavar="KIND",
                   help="section (Fig. 11b at h_star), finger (flexion plane), hand (3-D) or "
                        "map (margins over q1, q2; the pose is marked)")
    p.add_argument("--out", required=True, metavar="FILE", help="output file: .png, .svg or .pdf")
    p.add_argument("--foam", type=float, metavar="MM", help="foam thickness (default: the design's)")
    p.add_argument("--max-strain", type=float, metavar="X", help="compressible fraction of the foam")
    p.add_argument("--dpi", type=float, default=200.0,
                   help=f"resolution of a .png, {DPI_RANGE[0]:g} to {DPI_RANGE[1]:g} (default 200)")
    p.add_argument("--condition", choices=tuple(CONDITIONS), default=DEFAULT_CONDITION,
                   help="the map's design margin (--kind map): sound (default: soft_sound, over "
                        "the whole cage) or paper (condition (25): (24) at h_star)")
    add_object_args(p)
    add_json_arg(p)
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("sweep", help="optimise a grid of object ranges, foam bounds and max_strain into a CSV")
    add_design_arg(p)
    spec = "SPEC"
    p.add_argument("--radius", metavar=spec, help="object radii (mm): start:stop:step or a,b,c")
    p.add_argument("--r-min", metavar=spec, help="smallest object radii (mm), with --r-max")
    p.add_argument("--r-max", metavar=spec, help="largest object radii (mm); ranges with r_min > r_max are skipped")
    p.add_argument("--foam-min", metavar=spec, help="lower foam bounds (mm; default the design's)")
    p.add_argument("--foam-max", metavar=spec, help="upper foam bounds (mm; default the design's)")
    p.add_argument("--foam", metavar=spec, help="fixed foam thicknesses (mm): grasp pose selection")
    p.add_argument("--max-strain", metavar=spec, help="max_strain values in (0, 1] (default the design's)")
    p.add_argument("--out", required=True, metavar="FILE.csv", help="the CSV (resumed if it exists)")
    add_executor_args(p)
    p.add_argument("--exact", action="store_true", help="add the exact grasp range of each optimum")
    p.add_argument("--condition", choices=("sound", "paper"), default="sound",
                   help="the soft condition maximised (sound: certified per class; paper: (24))")
    p.add_argument("--tolerance", type=float, default=EXACT_TOLERANCE, metavar="MM",
                   help="error bound of the exact check (default 0.25)")
    add_object_args(p, multiple=True)
    add_json_arg(p)
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("export-urdf", help="write the hand's URDF (and a pose as SRDF)")
    add_design_arg(p)
    _pose_args(p, required=False)
    p.add_argument("--foam", type=float, metavar="MM", help="foam thickness (default: the design's)")
    p.add_argument("--out", required=True, metavar="FILE.urdf", help="the URDF; a pose goes to FILE.srdf")
    add_json_arg(p)
    p.set_defaults(func=cmd_export)
