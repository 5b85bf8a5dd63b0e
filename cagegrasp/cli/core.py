"""The core subcommands: ``check``, ``check2d``, ``paper`` and ``designs``.

Exit codes: 0 the condition holds; 1 it does not hold; 2 bad input (the
message names the field, the value and what is allowed; never a traceback);
3 a solver failed. The JSON contract of every command is stated in docs/cli.md
and kept stable. Lengths in mm, angles in degrees.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from cagegrasp.cli.common import (
    EXIT_NO,
    EXIT_OK,
    add_design_arg,
    add_exact_args,
    add_json_arg,
    add_pose_args,
    add_range_args,
    budget_from_args,
    emit,
    mm,
    range_from_args,
    range_text,
    table,
)
from cagegrasp.cli.objects import add_object_args
from cagegrasp.design.conditions import CONDITIONS, DEFAULT_CONDITION
from cagegrasp.tolerances import EXACT_TOLERANCE, EXACT_TOLERANCE_2D
from cagegrasp.units import rad_to_deg

if TYPE_CHECKING:
    import argparse

    from cagegrasp.design.planar import DiscSystem


# ----------------------------------------------------------------- check
def _check_exact_json(args, design, r_lo, r_hi):
    from cagegrasp.kinematics.exact import conservatism, exact_grasp_range

    tol = EXACT_TOLERANCE if args.tolerance is None else args.tolerance
    res = exact_grasp_range(design, args.q1, args.q2, args.foam, args.max_strain, tolerance=tol,
                            **budget_from_args(args))
    out = res.to_json(r_lo, r_hi)
    cons = conservatism(design, args.q1, args.q2, args.foam, args.max_strain, tolerance=tol,
                        result=res)
    out["conservatism"] = cons
    return out


def cmd_check(args: argparse.Namespace) -> int:
    from cagegrasp.design.hand import load_design
    from cagegrasp.kinematics.quantities import check_pose

    if getattr(args, "object", None) is not None:
        from cagegrasp.cli.objects import cmd_check_object
        return cmd_check_object(args, _check_exact_json)

    design = load_design(args.design)
    r_lo, r_hi = range_from_args(args)
    res = check_pose(design, args.q1, args.q2, r_min=r_lo, r_max=r_hi,
                     foam=args.foam, max_strain=args.max_strain, condition=args.condition)
    payload = res.to_json()
    if args.exact:
        payload["exact"] = _check_exact_json(args, design, r_lo, r_hi)
    q = res.quantities
    rows = [("design", design.name), ("pose", f"q1 = {q.q1:g} deg, q2 = {q.q2:g} deg"),
            ("foam", f"{q.foam:g} mm (max_strain {q.max_strain:g})"),
            ("object radius", f"{r_lo:g} mm" if r_lo == r_hi else f"{r_lo:g} to {r_hi:g} mm"),
            ("d_tip", mm(q.d_tip)), ("h_open", mm(q.h_open)), ("L", mm(q.L)),
            ("h_star", mm(q.h_star)), ("D", mm(q.D)), ("a", mm(q.a)), ("R_fit", mm(q.R_fit)),
            ("S_axis", f"{mm(q.S_axis)} at z = {mm(q.z_soft)}")]
    deciding = CONDITIONS[res.condition]
    for k, eq in (("tip", "(22)"), ("side", "(23)"), ("soft", "(24) at h_star"),
                  ("soft_sound", "(whole cage)"), ("fit", "(12)-(13)")):
        rows.append((f"margin {k} {eq}", mm(res.margins[k]) + ("" if k in deciding else "  (reported)")))
    rows += [("design margin", f"{mm(res.margin)}, limited by {res.limiting} "
                               f"({res.condition} condition decides)"),
             ("verdict", ("holds" if res.holds else "does not hold")
              + ("" if res.applicable else f" (not applicable: {q.reason})"))]
    if args.exact:
        ex = payload["exact"]
        cons = ex["conservatism"]
        rows += [("exact rigid range", range_text(ex["rigid_range"])),
                 ("exact soft sup", mm(ex["soft_sup"])),
                 ("exact grasp range", range_text(ex["grasp_range"])),
                 ("exact bound", f"+- {ex['bound']:.3f} mm"),
                 ("exact verdict", str(ex["verdict"])),
                 ("(25) against exact", "no cage pocket" if cons["exact_lo"] is None else
                  f"(25) asks R > {cons['condition_25']:.3f} mm, exact R > "
                  f"{cons['exact_lo']:.3f} mm: {cons['difference']:+.3f} mm")]
    emit(args, payload, table(rows, "cagegrasp check: conditions (22)-(25), the sound soft condition "
                                    "and the fit condition"))
    return EXIT_OK if res.holds else EXIT_NO


# ----------------------------------------------------------------- check2d
def check2d_json(system: DiscSystem, radius: float) -> dict:
    """The JSON contract of ``check2d``: angles in degrees."""
    r = system.condition_21(radius)
    return {"caging": r.caging, "holds": r.holds, "theta": rad_to_deg(r.theta),
            "theta_soft": rad_to_deg(r.theta_soft)}


def cmd_check2d(args: argparse.Namespace) -> int:
    from cagegrasp.design.hand import check_positive
    from cagegrasp.design.planar import DiscSystem

    system = DiscSystem(args.r_rigid, args.r_soft, args.d12, args.d23, args.d31)
    radius = check_positive("radius", args.radius)
    payload = check2d_json(system, radius)
    if args.exact:
        from cagegrasp.kinematics.exact import exact_grasp_range_2d

        tol = EXACT_TOLERANCE_2D if args.tolerance is None else args.tolerance
        payload["exact"] = exact_grasp_range_2d(system, tolerance=tol, **budget_from_args(args)).to_json(
            radius, radius)
    rows = [("robots", f"r_rigid {system.r_rigid:g} mm, r_soft {system.r_soft:g} mm"),
            ("distances", f"d12 {system.d12:g}, d23 {system.d23:g}, d31 {system.d31:g} mm"),
            ("object radius", f"{radius:g} mm"),
            ("sum theta (17)", f"{payload['theta']:.3f} deg (caging needs <= 180)"),
            ("sum theta' (19)", f"{payload['theta_soft']:.3f} deg (grasping needs > 180)"),
            ("caging (16)-(17)", str(payload["caging"])), ("condition (21)", str(payload["holds"]))]
    if args.exact:
        ex = payload["exact"]
        rows += [("exact grasp range", range_text(ex["grasp_range"])),
                 ("exact rigid range", range_text(ex["rigid_range"])),
                 ("exact bound", f"+- {ex['bound']:.3f} mm"), ("exact verdict", str(ex["verdict"]))]
    emit(args, payload, table(rows, "cagegrasp check2d: condition (21), three disc robots"))
    return EXIT_OK if payload["holds"] else EXIT_NO


# ----------------------------------------------------------------- paper
PAPER_III = dict(r_rigid=168.0, r_soft=198.0, radius=150.0, d=600.0)
PAPER_IV = dict(d_tip=68.0, L=77.0, D=126.0, a=45.0, radius=42.5)
PAPER_IV_POSE = (0.0, 30.0)  #: where the bundled maeda2012 reaches the figures of IV-C (deg)


def paper_json(exact: bool = True) -> dict:
    """Both examples of the paper (docs/geometry.md section 7), computed by the project.

    With ``exact`` (the default; about a second), the exact grasp ranges of
    Section III-B (0.1 mm) and of the bundled hand at the Section IV pose (0.25 mm)
    stand beside the closed-form figures.
    """
    from cagegrasp.design.conditions import side_margin, soft_margin, tip_margin
    from cagegrasp.design.planar import equilateral

    p3 = PAPER_III
    with_foam = equilateral(p3["r_rigid"], p3["r_soft"], p3["d"])
    no_foam = equilateral(p3["r_rigid"], p3["r_rigid"], p3["d"])
    s3, s3n = check2d_json(with_foam, p3["radius"]), check2d_json(no_foam, p3["radius"])
    p4 = PAPER_IV
    m = {"tip": tip_margin(p4["radius"], p4["d_tip"]), "side": side_margin(p4["radius"], p4["L"]),
         "soft": soft_margin(p4["radius"], p4["D"], p4["a"])}
    worst = min(("tip", "side", "soft"), key=lambda k: m[k])
    s4 = {"margin": m[worst], "holds": all(v > 0 for v in m.values()), "limiting": worst,
          "threshold": p4["radius"] - m[worst], "margins": m, "inputs": dict(p4)}
    from cagegrasp.design.hand import load_design
    from cagegrasp.kinematics.quantities import check_pose

    design = load_design("maeda2012")
    hand = check_pose(design, *PAPER_IV_POSE, radius=p4["radius"]).to_json()
    hand.update(design="maeda2012", q1=PAPER_IV_POSE[0], q2=PAPER_IV_POSE[1])
    out = {"section3": s3, "section3_no_foam": s3n, "section4": s4, "section4_design": hand}
    if exact:
        from cagegrasp.kinematics.exact import exact_grasp_range_2d

        s3["exact"] = exact_grasp_range_2d(with_foam, tolerance=EXACT_TOLERANCE_2D).to_json(p3["radius"], p3["radius"])
        s3n["exact"] = exact_grasp_range_2d(no_foam, tolerance=EXACT_TOLERANCE_2D).to_json(p3["radius"], p3["radius"])
        from cagegrasp.kinematics.exact import exact_grasp_range

        hand["exact"] = exact_grasp_range(design, *PAPER_IV_POSE, tolerance=EXACT_TOLERANCE).to_json(
            p4["radius"], p4["radius"])
    return out


def cmd_paper(args: argparse.Namespace) -> int:
    out = paper_json(exact=not args.no_exact)
    s3, s3n, s4 = out["section3"], out["section3_no_foam"], out["section4"]
    lines = ["cagegrasp paper: the examples of Maeda et al. (2012)", "",
             "Section III-B: three disc robots, r_rigid 168, r_soft 198, R_obj 150, d_ij 600 mm",
             f"  sum theta  = {s3['theta']:.2f} deg (<= 180: caging {s3['caging']})",
             f"  sum theta' = {s3['theta_soft']:.2f} deg (> 180: condition (21) {s3['holds']})",
             f"  without foam: caging {s3n['caging']}, condition (21) {s3n['holds']}"]
    for key, label in (("section3", "with foam"), ("section3_no_foam", "without foam")):
        ex = out[key].get("exact")
        if ex:
            lines.append(f"  exact grasp range {label}: {range_text(ex['grasp_range'])} "
                         f"+- {ex['bound']:.2f} mm, rigid caging {range_text(ex['rigid_range'])}")
    p = s4["inputs"]
    lines += ["", f"Section IV-C: d_tip {p['d_tip']:g}, L {p['L']:g}, D {p['D']:g}, "
              f"a {p['a']:g}, R_obj {p['radius']:g} mm",
              f"  max(d_tip/sqrt3, L/2, D/sqrt3 - a) = {s4['threshold']:.2f} mm",
              f"  margin {s4['margin']:.2f} mm, limited by {s4['limiting']}; condition (25) "
              f"{'holds' if s4['holds'] else 'fails'}"]
    h = out["section4_design"]
    lines += [f"  bundled design maeda2012 at q1 = {h['q1']:g}, q2 = {h['q2']:g} deg: d_tip "
              f"{h['d_tip']:.1f}, L {h['L']:.1f}, D {h['D']:.1f}, a {h['a']:.1f}, R_fit "
              f"{h['R_fit']:.1f} mm; margin {h['margin']:.2f} mm ({h['limiting']}), "
              f"{'holds' if h['holds'] else 'fails'}"]
    if "exact" in h:
        ex = h["exact"]
        lines.append(f"  exact grasp range there: {range_text(ex['grasp_range'])} +- "
                     f"{ex['bound']:.2f} mm, R_obj 42.5: {ex['verdict']}")
    emit(args, out, "\n".join(lines))
    return EXIT_OK


# ----------------------------------------------------------------- designs
def cmd_designs(args: argparse.Namespace) -> int:
    from cagegrasp.design.hand import bundled_designs, load_design

    designs = {name: load_design(name).to_dict() for name in sorted(bundled_designs())}
    lines = []
    for name, d in designs.items():
        lines.append(f"{name}:")
        for k, v in d.items():
            if k != "name":
                lines.append(f"  {k:<20} {v}")
    emit(args, designs, "\n".join(lines))
    return EXIT_OK


# ----------------------------------------------------------------- parser
def register(sub: argparse._SubParsersAction) -> None:
    """Add ``check``, ``check2d``, ``paper`` and ``designs`` to the ``cagegrasp`` parser."""
    p = sub.add_parser("check", help="the paper's conditions at a pose")
    add_design_arg(p)
    add_pose_args(p)
    add_range_args(p)
    p.add_argument("--condition", choices=tuple(CONDITIONS), default=DEFAULT_CONDITION,
                   help="which soft margin decides 'holds': sound (default, soft_sound) or paper ((24))")
    add_exact_args(p, EXACT_TOLERANCE, "(necessary and sufficient) range")
    add_object_args(p)
    add_json_arg(p)
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("check2d", help="condition (21) for three disc robots")
    for flag, h in (("--r-rigid", "rigid radius"), ("--r-soft", "soft radius"),
                    ("--radius", "object radius"), ("--d12", "distance 1-2"),
                    ("--d23", "distance 2-3"), ("--d31", "distance 3-1")):
        p.add_argument(flag, type=float, required=True, metavar="MM", help=f"{h} (mm)")
    add_exact_args(p, EXACT_TOLERANCE_2D, "grasp range")
    add_json_arg(p)
    p.set_defaults(func=cmd_check2d)

    p = sub.add_parser("paper", help="reproduce both examples of the paper")
    p.add_argument("--no-exact", action="store_true", help="leave out the exact ranges (about 1 s)")
    add_json_arg(p)
    p.set_defaults(func=cmd_paper)

    p = sub.add_parser("designs", help="list the bundled designs")
    add_json_arg(p)
    p.set_defaults(func=cmd_designs)
