"""``cagegrasp codesign``: the hand's dimensions and one foam for a set of object ranges."""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING

from cagegrasp.cli.common import EXIT_NO, EXIT_OK, add_executor_args, add_json_arg, emit, mm, table
from cagegrasp.design.conditions import DEFAULT_CONDITION
from cagegrasp.tolerances import EXACT_TOLERANCE

if TYPE_CHECKING:
    import argparse


def cmd_codesign(args: argparse.Namespace) -> int:
    from cagegrasp.design.bounds import load_bounds
    from cagegrasp.design.hand import load_design
    from cagegrasp.exceptions import InvalidParameterError
    from cagegrasp.optimize.codesign import codesign_problem, make_problem

    base = load_design(args.base)
    bounds = load_bounds(args.bounds, base, field="--bounds")
    if args.cover is None and args.poses is not None:
        raise InvalidParameterError("--poses", args.poses, "only with --cover R_LO R_HI")
    if args.cover is not None and args.poses is None:
        raise InvalidParameterError("--poses", None, "give --poses P with --cover")
    if (args.objects is None) == (args.cover is None):
        raise InvalidParameterError("--objects", args.objects, "give --objects SPEC or --cover R_LO R_HI --poses P")
    objects, placed = args.objects, {}
    if objects is not None:  # radius ranges and objects of any shape (docs/objects.md)
        from cagegrasp.cli.objects import codesign_objects

        objects, placed = codesign_objects(args.objects, args.object_units)
    pb = make_problem(base, bounds, objects=objects, cover=args.cover, poses=args.poses,
                      max_strain=args.max_strain, condition=args.condition, starts=args.starts,
                      seed=args.seed, tolerance=args.tolerance)
    out = None
    if args.out is not None:
        from pathlib import Path

        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise InvalidParameterError("--out", str(out), "must be a folder")
        if not out.parent.is_dir():
            raise InvalidParameterError("--out", str(out), f"folder {out.parent} does not exist")
    bar = None
    if sys.stderr.isatty() and not args.json:
        from tqdm import tqdm

        bar = tqdm(total=pb.starts, unit="start", dynamic_ncols=True)
    try:
        res = codesign_problem(pb, jobs=args.jobs, scheduler=args.scheduler,
                               exact=not args.no_exact,
                               progress=None if bar is None else (lambda i: bar.update()),
                               scheduler_timeout=args.scheduler_timeout)
    finally:
        if bar is not None:
            bar.close()
    payload = res.to_json()
    blocked = None
    if placed:
        from cagegrasp.cli.objects import codesign_placements

        blocked = codesign_placements(res, pb, placed, payload, certify=not args.no_exact)
    files = None
    if out is not None:
        from cagegrasp.studies.codesign_output import write_outputs

        files = write_outputs(res, out, payload if placed else None)
    if files:
        payload["files"] = files
    d = res.design
    rows = [("base", base.name), ("varied", ", ".join(res.varied) or "nothing"),
            ("finger_base_radius", mm(d.finger_base_radius)),
            ("link_lengths", ", ".join(f"{x:.3f}" for x in d.link_lengths) + " mm"),
            ("link_thickness", mm(d.link_thickness)), ("link_width", mm(d.link_width)),
            ("foam (shared)", mm(d.foam))]
    for i, r in enumerate(payload["ranges"]):
        ex = r["exact"] or {}
        gr = ex.get("grasp_range")
        cert = "" if not ex else (f"; exact ({gr[0]:.2f}, {gr[1]:.2f}] mm, {ex.get('verdict')}"
                                  if gr else f"; exact: {ex.get('verdict')}")
        rows.append((f"range {i}: {r['r_min']:.3f}-{r['r_max']:.3f} mm",
                     f"q1 {r['q1']:.3f}, q2 {r['q2']:.3f} deg; margin {r['margin']:.3f} mm "
                     f"({r['limiting']}){cert}"))
        if i in placed:
            obj, ins = placed[i]
            pl = r.get("placement")
            rows.append((f"  object {obj.name}", f"{obj.spec}; radius used {ins.best.certain:.3f} "
                         "mm; " + (f"placement clearance {pl['clearance']:.3f} mm" if pl else
                                   "no placement: " + r["placement_limiting"])
                         + (f" (pose of {r['pose_source']})" if r.get("pose_source") else "")))
    feasible, certified = payload["feasible"], payload["certified"]
    low = min(payload["ranges"], key=lambda r: r["margin"])
    rows += [("worst margin", f"{payload['margin']:.4f} mm ({low['limiting']})"),
             ("feasible", "yes" if feasible else "no" + ("" if blocked is None else
                                                         f": no placement ({blocked})")),
             ("certified", "skipped" if args.no_exact else ("yes" if certified else "no")),
             ("status", f"{res.status}; {res.starts} starts, {res.converged}/{res.solves} joint "
                        f"solves converged, {res.seconds:.1f} s, {res.executor}")]
    if res.at_bounds:
        rows.append(("at bounds", ", ".join(f"{k} ({s})" for k, s in res.at_bounds.items())))
    if res.advice:
        rows.append(("advice", res.advice))
    if files:
        rows.append(("output", str(out)))
    emit(args, payload, table(rows, f"cagegrasp codesign ({res.condition} condition)"))
    ok = feasible and (args.no_exact or certified) and blocked is None
    return EXIT_OK if ok else EXIT_NO


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``codesign`` to the ``cagegrasp`` parser."""
    p = sub.add_parser("codesign", help="choose the hand's dimensions and one foam for a set of "
                       "object ranges (certified by the exact check)")
    p.add_argument("--base", required=True, metavar="DESIGN",
                   help="a bundled design or a design file: every key that is not varied")
    p.add_argument("--bounds", required=True, metavar="FILE.toml",
                   help="min/max per varied key (see design/codesign-example.toml)")
    p.add_argument("--objects", action="append", metavar="SPEC|FILE",
                   help="object radius ranges (mm), e.g. 20-25,30,40-45, or an object (a primitive "
                        "such as box:70,50,40, a bundled object, a mesh or an object file: its "
                        "certain inscribed radius, and its placement at the answer); repeatable")
    p.add_argument("--object-units", choices=("mm", "m"), default="mm",
                   help="the units of a mesh file in --objects (default mm)")
    p.add_argument("--cover", nargs=2, type=float, metavar=("R_LO", "R_HI"),
                   help="cover every radius in [R_LO, R_HI] (mm) with --poses contiguous ranges")
    p.add_argument("--poses", type=int, metavar="P", help="the number of poses of --cover")
    p.add_argument("--condition", choices=("sound", "paper"), default=None,
                   help=f"the soft condition (default {DEFAULT_CONDITION}, as optimize)")
    p.add_argument("--max-strain", type=float, metavar="X", help="compressible fraction of the foam")
    p.add_argument("--starts", type=int, default=32, metavar="N", help="multistart size (default 32)")
    p.add_argument("--seed", type=int, default=0, help="the Sobol sample's seed (default 0)")
    p.add_argument("--tolerance", type=float, default=EXACT_TOLERANCE, metavar="MM",
                   help=f"error bound of the exact check (default {EXACT_TOLERANCE:g})")
    p.add_argument("--no-exact", action="store_true", help="skip the exact certification")
    add_executor_args(p)
    p.add_argument("--out", metavar="DIR", help="write design.toml, result.json, hand.urdf, "
                   "hand.srdf and coverage.png into DIR")
    add_json_arg(p)
    p.set_defaults(func=cmd_codesign)
