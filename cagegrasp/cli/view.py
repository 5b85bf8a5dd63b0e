"""The ``view`` command: the hand in 3-D as one offline HTML page or a ``.glb``.

``cagegrasp view DESIGN --q1 DEG --q2 DEG [--foam MM] [--max-strain X] [--radius MM]
[--pocket] [--soft-room] --out FILE.html|FILE.glb [--json]``

Writes :func:`cagegrasp.view.hand_view`: the palm, the cuboid links, the
knuckles, the translucent foam, the ball, the hand axis with ``h_star`` and
``h_open`` marked and, with ``--pocket``, the cage pocket of the ball coloured by
whether the ball presses the foam there; ``--soft-room`` adds the pocket's
centres where the ball touches no foam. Exit 0 written, 2 bad input.
"""

from __future__ import annotations

from cagegrasp.cli.common import EXIT_OK, add_design_arg, add_json_arg, add_pose_args, emit


def cmd_view(args) -> int:
    from cagegrasp.design.hand import load_design
    from cagegrasp.view import hand_view
    from cagegrasp.view_scene import output_path

    output_path(args.out)  # a bad --out fails before any work
    design = load_design(args.design)
    res = hand_view(design, args.q1, args.q2, args.out, foam=args.foam,
                    max_strain=args.max_strain, radius=args.radius, pocket=args.pocket,
                    soft_room=args.soft_room)
    text = (f"cagegrasp view: wrote {res.path} ({res.bytes / 1e6:.2f} MB in {res.seconds:.2f} s)")
    if res.pocket is not None:
        p = res.pocket
        text += ("\n  cage pocket: empty (the ball escapes or does not fit)" if p.mesh is None else
                 f"\n  cage pocket: {p.nodes} grid nodes of {p.spacing:.2f} mm, surface within "
                 f"{p.bound:.2f} mm; the ball presses the foam on "
                 f"{100 * float(p.presses_foam.mean()):.0f}% of it")
    emit(args, res.to_json(), text)
    return EXIT_OK


def register(sub) -> None:
    p = sub.add_parser("view", help="the hand in 3-D: an offline HTML page or a .glb")
    add_design_arg(p)
    add_pose_args(p)
    p.add_argument("--radius", type=float, metavar="MM", help="the ball's radius (mm)")
    p.add_argument("--pocket", action="store_true",
                   help="add the cage pocket of the ball (needs --radius)")
    p.add_argument("--soft-room", action="store_true",
                   help="add the pocket's centres where the ball touches no foam (needs --radius)")
    p.add_argument("--out", required=True, metavar="FILE",
                   help="the file to write: .html (opens offline in a browser) or .glb (Blender)")
    add_json_arg(p)
    p.set_defaults(func=cmd_view)
