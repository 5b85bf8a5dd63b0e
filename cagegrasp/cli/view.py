"""The ``view`` command: the hand in 3-D as one offline HTML page or a ``.glb``.

``cagegrasp view DESIGN --q1 DEG --q2 DEG [--foam MM] [--max-strain X] [--radius MM]
[--object SPEC|FILE] [--pocket] [--soft-room] --out FILE.html|FILE.glb [--json]``

Writes :func:`cagegrasp.studies.view.hand_view`: the palm, the cuboid links, the
knuckles, the translucent foam, the ball, the hand axis with ``h_star`` and
``h_open`` marked and, with ``--pocket``, the cage pocket of the ball coloured by
whether the ball presses the foam there; ``--soft-room`` adds the pocket's
centres where the ball touches no foam. ``--object`` draws an object of any shape at its
placement (docs/objects.md section 3). Exit 0 written, 1 the object has no placement (the
hand is drawn alone and the blocking part named), 2 bad input.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from cagegrasp.cli.common import EXIT_NO, EXIT_OK, add_design_arg, add_json_arg, add_pose_args, emit
from cagegrasp.cli.objects import add_object_args

if TYPE_CHECKING:
    import argparse


def cmd_view(args: argparse.Namespace) -> int:
    from cagegrasp.design.hand import load_design
    from cagegrasp.studies.view import hand_view
    from cagegrasp.studies.view_scene import output_path

    output_path(args.out, "--out")  # a bad --out fails before any work
    design = load_design(args.design)
    extra, notes, placement = (), (), None
    if args.object is not None:
        extra, notes, placement = _object_items(args, design)
    res = hand_view(design, args.q1, args.q2, args.out, foam=args.foam,
                    max_strain=args.max_strain, radius=args.radius, pocket=args.pocket,
                    soft_room=args.soft_room, extra=extra, notes=notes)
    text = (f"cagegrasp view: wrote {res.path} ({res.bytes / 1e6:.2f} MB in {res.seconds:.2f} s)")
    out = res.to_json()
    if placement is not None:
        out.update(placement)
        text += "\n  " + notes[0]
    if res.pocket is not None:
        p = res.pocket
        text += ("\n  cage pocket: empty (the ball escapes or does not fit)" if p.mesh is None else
                 f"\n  cage pocket: {p.nodes} grid nodes of {p.spacing:.2f} mm, surface within "
                 f"{p.bound:.2f} mm; the ball presses the foam on "
                 f"{100 * float(p.presses_foam.mean()):.0f}% of it")
    emit(args, out, text)
    return EXIT_OK if placement is None or placement["placement"] is not None else EXIT_NO


def _object_items(args, design):
    """The object at its placement as a scene item, a legend note, and the JSON contract's
    ``object`` and ``placement`` (``placement`` null with ``limiting`` when there is none: the
    view then shows the hand alone)."""
    from cagegrasp.cli.objects import object_json, objects_from_args
    from cagegrasp.design.objects import inscribed_sphere
    from cagegrasp.exceptions import InvalidParameterError
    from cagegrasp.kinematics.placement import Placement, search_placement
    from cagegrasp.studies.view_scene import placed

    if args.pocket or args.soft_room:
        raise InvalidParameterError("--pocket", True, "the pocket is drawn for a ball: give --radius, "
                                    "not --object")
    (obj,) = objects_from_args(args)
    ins = inscribed_sphere(obj)
    pl = search_placement(design, obj, ins, args.q1, args.q2, foam=args.foam, max_strain=args.max_strain)
    out = {"object": object_json(obj, ins)}
    if isinstance(pl, Placement):
        out["placement"] = pl.to_json()
        note = (f"{obj.name} at its placement: clearance {pl.clearance:.2f} mm to the rigid parts "
                f"(nearest: {pl.nearest}); inscribed sphere {ins.best.radius:.2f} mm")
        item = placed(obj.trimesh(), pl.T_hand_object, (0.6, 0.3, 0.85, 0.9), f"object: {obj.name}")
        return (item,), (note,), out
    out["placement"], out["limiting"] = None, pl.limiting
    return (), (f"{obj.name}: no placement ({pl.limiting})",), out


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="the hand in 3-D: an offline HTML page or a .glb")
    add_design_arg(p)
    add_pose_args(p)
    p.add_argument("--radius", type=float, metavar="MM", help="the ball's radius (mm)")
    add_object_args(p)
    p.add_argument("--pocket", action="store_true",
                   help="add the cage pocket of the ball (needs --radius)")
    p.add_argument("--soft-room", action="store_true",
                   help="add the pocket's centres where the ball touches no foam (needs --radius)")
    p.add_argument("--out", required=True, metavar="FILE",
                   help="the file to write: .html (opens offline in a browser) or .glb (Blender)")
    add_json_arg(p)
    p.set_defaults(func=cmd_view)
