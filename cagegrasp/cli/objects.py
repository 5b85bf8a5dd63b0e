"""The ``object`` subcommand and the ``--object`` flags shared by other commands.

``cagegrasp object SPEC|FILE [--object-units mm|m] [--json]`` prints the object's
largest inscribed sphere and its bound, the other spheres, its volume, bounding box
and watertightness (docs/objects.md). Exit 0, or 2 for bad input (a mesh that is
not watertight, empty, flat, too large or unreadable).
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from cagegrasp.cli.common import EXIT_OK, add_json_arg, emit, table

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from matplotlib.figure import Figure

    from cagegrasp.design.hand import HandDesign
    from cagegrasp.design.objects import Inscribed, ObjectModel
    from cagegrasp.kinematics.placement import NoPlacement, Placement
    from cagegrasp.optimize.codesign import CodesignProblem, CodesignResult


def add_object_args(p: argparse.ArgumentParser, multiple: bool = False) -> None:
    """``--object SPEC|FILE [--object-units mm|m]`` (``multiple``: the flag may be repeated)."""
    p.add_argument("--object", action="append" if multiple else "store", metavar="SPEC|FILE",
                   help="the object: a primitive (sphere:R, box:X,Y,Z, cylinder:R,H, capsule:R,H, "
                        "ellipsoid:A,B,C in mm), a bundled object (can, box, bottle, mug, dumbbell), "
                        "a mesh (.stl .obj .ply .glb .gltf) or an object file (.toml)")
    p.add_argument("--object-units", choices=("mm", "m"), default="mm",
                   help="the units of a mesh file (default mm)")


def objects_from_args(args: argparse.Namespace) -> list[ObjectModel]:
    """The objects of ``--object`` (loaded and validated), after checking that no radius is given."""
    from cagegrasp.design.objects import load_object
    from cagegrasp.exceptions import InvalidParameterError
    for flag in ("radius", "r_min", "r_max"):
        if getattr(args, flag, None) is not None:
            raise InvalidParameterError("--object", args.object, "give --object or --radius/--r-min/"
                                        "--r-max, not both")
    values = args.object if isinstance(args.object, list) else [args.object]
    return [load_object(v, args.object_units, field="--object") for v in values]


def placement_rows(objects: Sequence[ObjectModel], inscribed: Sequence[Inscribed],
                   placements: Sequence[Placement | NoPlacement]) -> list[tuple[str, str]]:
    """The readable rows of each object's sphere and placement."""
    from cagegrasp.kinematics.placement import Placement
    rows = []
    for obj, ins, pl in zip(objects, inscribed, placements):
        b = ins.best
        rows.append((f"object {obj.name}", f"{obj.spec}; inscribed sphere {b.radius:.3f} +- "
                     f"{b.bound:.3f} mm, radius used {b.certain:.3f} mm"))
        if isinstance(pl, Placement):
            q = pl.quaternion_wxyz
            p = pl.position
            rows.append(("  placement", f"position ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) mm, "
                         f"quaternion wxyz ({q[0]:.4f}, {q[1]:.4f}, {q[2]:.4f}, {q[3]:.4f})"))
            rows.append(("  clearance", f"{pl.clearance:.3f} mm (grasp pose {pl.fit_clearance:.3f}, "
                         f"closing path >= {pl.closing_clearance:.3f}; nearest: {pl.nearest})"))
        else:
            rows.append(("  placement", "none: " + pl.limiting))
    return rows


def cmd_check_object(args: argparse.Namespace, exact_json: Callable[..., dict | None]) -> int:
    """``check --object``: the conditions for the object's sphere and its placement at the pose
    (``exact_json(args, design, r_lo, r_hi)``: the exact check's JSON, as ``check --exact``)."""
    from cagegrasp.cli.common import EXIT_NO
    from cagegrasp.design.hand import load_design
    from cagegrasp.kinematics.placement import Placement, search_placement
    from cagegrasp.kinematics.quantities import check_pose
    from cagegrasp.optimize.objects import object_entry, prepare_object

    design = load_design(args.design)
    prepared = [prepare_object(o) for o in objects_from_args(args)]
    obj, ins = prepared[0]
    r = ins.best.certain
    res = check_pose(design, args.q1, args.q2, r_min=r, r_max=r, foam=args.foam,
                     max_strain=args.max_strain, condition=args.condition)
    pl = search_placement(design, obj, ins, args.q1, args.q2, args.foam, args.max_strain)
    payload = res.to_json()
    payload.update(object_entry(obj, ins, pl))
    placed = isinstance(pl, Placement)
    holds = bool(res.holds and placed)
    if args.exact:
        payload["exact"] = exact_json(args, design, r, r)
        holds = holds and payload["exact"]["verdict"] == "holds"
    payload["sphere_holds"] = bool(res.holds)
    payload["holds"] = holds
    if not placed:
        payload["limiting"] = pl.limiting
    rows = [("design", design.name), ("pose", f"q1 = {args.q1:g} deg, q2 = {args.q2:g} deg"),
            ("sphere margin", f"{res.margin:.3f} mm, limited by {res.limiting}")]
    rows += placement_rows([obj], [ins], [pl])
    if args.exact:
        rows.append(("exact verdict (sphere)", str(payload["exact"]["verdict"])))
    rows.append(("verdict", "holds" if holds else "does not hold"))
    emit(args, payload, table(rows, "cagegrasp check --object: the inscribed sphere's conditions "
                                    "and the real shape's placement"))
    return EXIT_OK if holds else EXIT_NO


def cmd_optimize_object(args: argparse.Namespace) -> int:
    """``optimize --object``: the optimum for the objects' spheres with every placement."""
    from cagegrasp.cli.common import EXIT_NO, budget_from_args
    from cagegrasp.design.hand import load_design
    from cagegrasp.exceptions import InvalidParameterError
    from cagegrasp.kinematics.exact import check_tolerance
    from cagegrasp.optimize.optimizer import optimize
    from cagegrasp.tolerances import EXACT_TOLERANCE

    design = load_design(args.design)
    objects = objects_from_args(args)
    certify = not args.no_certify
    if args.tolerance is not None and not certify:
        raise InvalidParameterError("--tolerance", args.tolerance, "is not used with --no-certify")
    tol = EXACT_TOLERANCE if args.tolerance is None else args.tolerance
    if certify:
        check_tolerance(tol)
    for flag in ("plot", "out"):
        if getattr(args, flag, None):
            raise InvalidParameterError(f"--{flag}", getattr(args, flag),
                                        "is not available with --object yet")
    res = optimize(design, foam=args.foam, foam_bounds=args.foam_bounds,
                   max_strain=args.max_strain, condition=args.condition, certify=certify,
                   tolerance=tol, object=objects, **budget_from_args(args))
    payload = res.to_json()
    r = res.result
    rows = [("design", design.name),
            ("sphere radii", f"{r.r_min:.3f} mm" if r.r_min == r.r_max else
             f"{r.r_min:.3f} to {r.r_max:.3f} mm"),
            ("pose", f"q1 = {r.q1:.4f} deg, q2 = {r.q2:.4f} deg ({res.status}; "
                     f"{res.tried_poses} pose(s) tried)"),
            ("foam", f"{r.foam:.4f} mm"),
            ("design margin", f"{r.margin:.3f} mm (sphere), limited by {r.limiting}")]
    if r.certified is not None:
        rows.append(("certified verdict", str(r.certified.get("verdict"))))
    rows += placement_rows(res.objects, res.inscribed, res.placements)
    rows.append(("feasible", str(res.feasible) + ("" if res.feasible else f": {res.limiting}")))
    emit(args, payload, table(rows, "cagegrasp optimize --object: the sphere's optimum with the "
                                    "real shapes placed"))
    return EXIT_OK if res.feasible else EXIT_NO


def codesign_objects(values: Sequence[str], units: str = "mm",
                     ) -> tuple[list[tuple[float, float]], dict[int, tuple[ObjectModel, Inscribed]]]:
    """``codesign --objects`` (repeatable): ``(ranges, placed)``.

    A value made of numbers, commas and dashes is a list of radius ranges
    (``20-25,30``, mm); any other value is an object (a primitive spec, a bundled
    object, a mesh or an object file), which contributes the range
    ``[r - bound, r - bound]`` of its certain inscribed radius (docs/objects.md).
    ``ranges``: every range in the order given; ``placed``: range index ->
    ``(ObjectModel, Inscribed)`` for the ranges that come from objects.
    """
    import re

    from cagegrasp.exceptions import InvalidParameterError
    from cagegrasp.optimize.codesign import parse_objects
    from cagegrasp.optimize.objects import prepare_object

    ranges, placed = [], {}
    for v in values:
        if re.fullmatch(r"[\d.eE+\-,\s]+", v):
            ranges.extend(parse_objects(v, "--objects"))
            continue
        from cagegrasp.design.objects import load_object

        obj, ins = prepare_object(load_object(v, units, field="--objects"))
        r = float(ins.best.certain)
        if not r > 0:
            raise InvalidParameterError("--objects", v, "its inscribed sphere has no certain "
                                        f"radius ({ins.best.radius:.3g} +- {ins.best.bound:.3g} mm)")
        placed[len(ranges)] = (obj, ins)
        ranges.append((r, r))
    return ranges, placed


def codesign_placements(res: CodesignResult, pb: CodesignProblem,
                        placed: dict[int, tuple[ObjectModel, Inscribed]], payload: dict,
                        certify: bool = True) -> str | None:
    """Each object's placement on the co-designed hand, added to ``payload["ranges"][i]``
    (the JSON contract's ``object`` and ``placement``; null with ``placement_limiting``).

    At the range's own pose first. Where the object has none there, its pose on the
    co-designed hand (its dimensions and shared foam fixed) is chosen again by
    ``optimize(design, object=...)``, which tries the grid poses best sphere margin first
    and certifies the one it returns: the range entry then carries that pose, its margins
    and exact check, and ``pose_source`` ``"optimize --object"``; the worst margin and the
    verdicts are recomputed over the ranges. Returns the first blocking part, or None
    when every object is placed (only then can the answer be feasible).
    """
    from cagegrasp.kinematics.placement import Placement
    from cagegrasp.optimize.objects import object_entry, placement_at
    from cagegrasp.optimize.optimizer import optimize

    d, blocked = res.design, None
    for i, (obj, ins) in placed.items():
        entry = payload["ranges"][i]
        pl = placement_at(d, obj, ins, entry["q1"], entry["q2"], d.foam, pb.max_strain)
        if not isinstance(pl, Placement):
            alt = optimize(d, object=obj, foam=d.foam, max_strain=pb.max_strain,
                           condition=pb.condition, certify=certify, tolerance=pb.tolerance)
            if alt.feasible:
                r = alt.result
                cert = r.certified
                entry.update(q1=r.q1, q2=r.q2, margins=dict(r.margins), margin=r.margin,
                             limiting=r.limiting, exact=cert, pose_source="optimize --object",
                             certified=bool(cert is not None and cert.get("verdict") == "holds"))
                pl = alt.placement
        entry.update(object_entry(obj, ins, pl))
        if not isinstance(pl, Placement) and blocked is None:
            blocked = pl.limiting
    ranges = payload["ranges"]
    worst = min(range(len(ranges)), key=lambda k: ranges[k]["margin"])
    payload["sphere_feasible"] = bool(res.feasible)
    payload.update(margin=ranges[worst]["margin"], limiting=ranges[worst]["limiting"],
                   certified=bool(certify and all(r["certified"] for r in ranges)))
    payload["feasible"] = bool(payload["margin"] > 0 and blocked is None)
    if blocked is not None:
        payload["limiting"] = blocked
    return blocked


def object_json(obj: ObjectModel, ins: Inscribed) -> dict:
    """The JSON contract's ``object``: name, shape and the inscribed sphere (object frame, mm)."""
    return {"name": obj.name, "shape": obj.spec, "inscribed": ins.best.to_json()}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("object", help="an object's inscribed sphere, volume and bounding box",
                       description="The largest inscribed sphere of an object with its error "
                                   "bound (the conditions use radius - bound), the other local "
                                   "maxima, the volume, the bounding box (mm).")
    p.add_argument("object", metavar="SPEC|FILE", help="a primitive spec, a bundled object, a mesh "
                   "or an object file (see --help of check for the forms)")
    p.add_argument("--object-units", choices=("mm", "m"), default="mm",
                   help="the units of a mesh file (default mm)")
    add_json_arg(p)
    p.set_defaults(func=cmd_object)


def cmd_object(args: argparse.Namespace) -> int:
    from cagegrasp.design.objects import inscribed_sphere, load_object

    obj = load_object(args.object, args.object_units, field="object")
    ins = inscribed_sphere(obj)
    mesh = obj.trimesh()
    bounds = mesh.bounds.tolist()
    volume = float(mesh.volume) if not obj.is_primitive else _primitive_volume(obj)
    payload = {"object": object_json(obj, ins),
               "other_spheres": [s.to_json() for s in ins.others],
               "method": ins.method, "volume": volume, "bounding_box": bounds,
               "watertight": True, "convex": bool(obj.is_convex),
               "faces": None if obj.is_primitive else int(len(obj.faces)),
               "convex_pieces": len(obj.pieces) if obj.pieces else None}
    b = ins.best
    rows = [("object", f"{obj.name} ({obj.spec})"),
            ("inscribed sphere", f"radius {b.radius:.3f} mm +- {b.bound:.3f} mm at "
                                 f"({b.center[0]:.3f}, {b.center[1]:.3f}, {b.center[2]:.3f}) mm"),
            ("radius used", f"{b.certain:.3f} mm (radius - bound)"),
            ("method", ins.method)]
    for k, s in enumerate(ins.others):
        rows.append((f"other sphere {k + 1}", f"radius {s.radius:.3f} mm +- {s.bound:.3f} mm at "
                     f"({s.center[0]:.3f}, {s.center[1]:.3f}, {s.center[2]:.3f}) mm"))
    rows += [("volume", f"{volume:.1f} mm^3"),
             ("bounding box", "x [{:.3f}, {:.3f}], y [{:.3f}, {:.3f}], z [{:.3f}, {:.3f}] mm".format(
                 bounds[0][0], bounds[1][0], bounds[0][1], bounds[1][1], bounds[0][2], bounds[1][2])),
             ("watertight", "yes" + ("" if obj.is_primitive else f" ({len(obj.faces)} faces)")),
             ("convex", "yes" if obj.is_convex else "no")]
    emit(args, payload, table(rows, "cagegrasp object: the inscribed sphere (docs/objects.md)"))
    return EXIT_OK


def _primitive_volume(obj) -> float:
    """The exact volume of a primitive (mm^3)."""
    import math
    p = obj.params
    if obj.shape == "sphere":
        return 4.0 / 3.0 * math.pi * p[0] ** 3
    if obj.shape == "box":
        return p[0] * p[1] * p[2]
    if obj.shape == "cylinder":
        return math.pi * p[0] ** 2 * p[1]
    if obj.shape == "capsule":
        return math.pi * p[0] ** 2 * p[1] + 4.0 / 3.0 * math.pi * p[0] ** 3
    return 4.0 / 3.0 * math.pi * p[0] * p[1] * p[2]


def cmd_simulate_object(args: argparse.Namespace) -> int:
    """``simulate --object``: the object at its placement in MuJoCo, the caging and grasp tests
    with the real shape (``--test cage|grasp|both``, cagegrasp.sim.simulation_objects); ``--out DIR``
    writes model.xml (the caging model) with its pieces."""
    from pathlib import Path

    from cagegrasp.cli.common import EXIT_NO
    from cagegrasp.design.hand import load_design
    from cagegrasp.exceptions import InvalidParameterError, StorageError
    from cagegrasp.kinematics.placement import Placement, search_placement
    from cagegrasp.optimize.objects import object_entry, prepare_object
    from cagegrasp.sim.simulation_objects import object_caging_test, object_model_xml

    if getattr(args, "bisect", False):
        raise InvalidParameterError("--object", args.object, "is not available with --bisect "
                                    "(it bisects a ball's radius)")
    test = getattr(args, "test", None) or "both"
    design = load_design(args.design)
    obj, ins = prepare_object(objects_from_args(args)[0])
    pl = search_placement(design, obj, ins, args.q1, args.q2, args.foam, args.max_strain)
    payload = object_entry(obj, ins, pl)
    rows = [("design", design.name), ("pose", f"q1 = {args.q1:g} deg, q2 = {args.q2:g} deg")]
    rows += placement_rows([obj], [ins], [pl])
    if not isinstance(pl, Placement):
        payload.update(limiting=pl.limiting, caged=None)
        rows.append(("caging test", "not run: no placement"))
        emit(args, payload, table(rows, "cagegrasp simulate --object"))
        return EXIT_NO
    ok = True
    if test in ("cage", "both"):
        cage = object_caging_test(design, args.q1, args.q2, obj, pl.T_hand_object, args.foam,
                                  args.max_strain)
        payload["caging"] = cage.to_json()
        payload["caged"] = cage.caged
        ok = ok and cage.caged
        rows.append(("caging test", ("caged" if cage.caged else "escaped") + " (pushes of 3 g "
                     f"along {len(cage.directions)} directions; largest displacement "
                     f"{max(cage.displacement):.1f} mm)"))
    if test in ("grasp", "both"):
        from cagegrasp.sim.simulation_objects import object_grasp_test
        g = object_grasp_test(design, args.q1, args.q2, obj, pl.T_hand_object, args.foam,
                              args.max_strain, getattr(args, "foam_stiffness", None))
        payload["grasp"] = g.to_json()
        payload["grasp"]["support_radius"] = payload["grasp"].pop("radius")  # not a ball's
        payload["grasped"] = g.grasped
        ok = ok and g.grasped
        rows.append(("grasp test", f"{g.status} (closed from the open pose; pose error "
                     f"{g.pose_error:.2f} deg, normal force at rest {g.rest_force:.2f} N, "
                     f"largest displacement {g.max_displacement:.1f} mm)"))
    if args.out is not None:
        out = Path(args.out)
        try:
            out.mkdir(parents=True, exist_ok=True)
            (out / "model.xml").write_text(object_model_xml(design, args.q1, args.q2, obj,
                                                            pl.T_hand_object, args.foam,
                                                            args.max_strain))
        except OSError as e:
            raise StorageError("--out", str(out), e.strerror or str(e)) from None
        rows.append(("written", f"{out}/model.xml"))
    emit(args, payload, table(rows, "cagegrasp simulate --object: the real shape in MuJoCo"))
    return EXIT_OK if ok else EXIT_NO


def draw_placement(fig: Figure, args: argparse.Namespace, design: HandDesign, obj: ObjectModel, ins: Inscribed) -> dict:
    """``plot --object``: the object's placement at the pose, drawn on the hand figure
    (``--kind hand``; the other kinds show its sphere); the JSON's object and placement."""
    from cagegrasp.kinematics.placement import Placement, search_placement
    from cagegrasp.optimize.objects import object_entry

    pl = search_placement(design, obj, ins, args.q1, args.q2, args.foam, args.max_strain)
    if args.kind == "hand" and isinstance(pl, Placement):
        from cagegrasp.studies.figures_hand import draw_object
        draw_object(fig.axes[0], obj, pl.T_hand_object)
    out = object_entry(obj, ins, pl)
    if not isinstance(pl, Placement):
        out["limiting"] = pl.limiting
    return out
