"""The ``object`` subcommand and the ``--object`` flags shared by other commands.

``cagegrasp object SPEC|FILE [--object-units mm|m] [--json]`` prints the object's
largest inscribed sphere and its bound, the other spheres, its volume, bounding box
and watertightness (docs/objects.md). Exit 0, or 2 for bad input (a mesh that is
not watertight, empty, flat, too large or unreadable).
"""

from __future__ import annotations

import argparse

from cagegrasp.cli.common import EXIT_OK, add_json_arg, emit, table


def add_object_args(p: argparse.ArgumentParser, required: bool = False) -> None:
    """``--object SPEC|FILE [--object-units mm|m]``."""
    p.add_argument("--object", required=required, metavar="SPEC|FILE",
                   help="the object: a primitive (sphere:R, box:X,Y,Z, cylinder:R,H, capsule:R,H, "
                        "ellipsoid:A,B,C in mm), a bundled object (can, box, bottle, mug, dumbbell), "
                        "a mesh (.stl .obj .ply .glb .gltf) or an object file (.toml)")
    p.add_argument("--object-units", choices=("mm", "m"), default="mm",
                   help="the units of a mesh file (default mm)")


def object_from_args(args, value=None):
    from cagegrasp.design.objects import load_object
    return load_object(args.object if value is None else value, args.object_units,
                       field="--object")


def object_json(obj, ins) -> dict:
    """The JSON contract's ``object``: name, shape and the inscribed sphere (object frame, mm)."""
    return {"name": obj.name, "shape": obj.spec, "inscribed": ins.best.to_json()}


def register(sub) -> None:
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


def cmd_object(args) -> int:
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
