"""The ``simulate`` command: the physics check in MuJoCo (the ``sim`` extra).

``cagegrasp simulate DESIGN --q1 DEG --q2 DEG (--radius MM | --r-min MM --r-max MM)
[--foam MM] [--max-strain X] [--foam-stiffness N_PER_MM] [--test cage|grasp|both]
[--trials N] [--seed S] [--bisect] [--tolerance MM] [--json] [--out DIR]``

Runs :func:`cagegrasp.sim.simulation.simulate` (both ends of a range) or, with
``--bisect``, :func:`cagegrasp.sim.simulation.bisect_escape` (the simulated lower
end of the rigid range, bracketed by ``--r-min``/``--r-max`` or by the exact
check's ``E +- 1 mm``). Exit 0: every requested test passed (``--bisect``:
found); 1: a test failed; 2: bad input, or MuJoCo missing (the message names
the extra); 3: the simulation diverged.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from cagegrasp.cli.common import (
    EXIT_NO,
    EXIT_OK,
    add_design_arg,
    add_json_arg,
    add_pose_args,
    add_range_args,
    emit,
    range_from_args,
)
from cagegrasp.cli.objects import add_object_args
from cagegrasp.exceptions import InvalidParameterError
from cagegrasp.tolerances import BISECT_TOLERANCE_MM, EXACT_TOLERANCE

if TYPE_CHECKING:
    import argparse


def cmd_simulate(args: argparse.Namespace) -> int:
    from cagegrasp.design.hand import load_design
    from cagegrasp.sim.mjcf import import_mujoco

    mujoco = import_mujoco()  # exit 2 naming the extra before any work
    if getattr(args, "object", None) is not None:
        from cagegrasp.cli.objects import cmd_simulate_object
        return cmd_simulate_object(args)
    design = load_design(args.design)
    if args.foam_stiffness is not None:
        design = design.replace(foam_stiffness=args.foam_stiffness)
    if args.bisect:
        return _bisect(args, design, mujoco)
    from cagegrasp.sim.simulation import simulate
    from cagegrasp.studies.simulation_output import check_output_folder, summary_lines, write_outputs

    lo, hi = range_from_args(args)
    if args.out is not None:
        check_output_folder(args.out)  # a bad --out fails before the simulation (created after)
    try:
        res = simulate(design, args.q1, args.q2, lo, hi, foam=args.foam, max_strain=args.max_strain,
                       test=args.test, trials=args.trials, seed=args.seed,
                       record=args.out is not None)
    except InvalidParameterError as exc:  # both ends are --radius when it was given
        if args.radius is None or exc.field not in ("r_min", "r_max"):
            raise
        raise InvalidParameterError("--radius", exc.value, exc.allowed) from None
    payload = res.to_json()
    lines = summary_lines(res)
    if args.out is not None:
        payload["out"] = write_outputs(design, res, args.out)
        lines.append("  wrote " + ", ".join(payload["out"].values()))
    emit(args, payload, "\n".join(lines))
    return EXIT_OK if res.holds else EXIT_NO


def _bisect(args, design, mujoco) -> int:
    from cagegrasp.kinematics.exact import exact_grasp_range
    from cagegrasp.sim.simulation import bisect_escape, bisect_inputs

    if args.radius is not None:
        raise InvalidParameterError("--radius", args.radius, "--bisect takes a bracket --r-min MM "
                                    "--r-max MM (or none: the exact E +- 1 mm)")
    if args.out is not None:
        raise InvalidParameterError("--out", args.out, "is not written by --bisect")
    given = args.r_min is not None or args.r_max is not None
    if given:  # every input checked before the exact check runs
        lo, hi = range_from_args(args)
        bisect_inputs(design, lo, hi, args.tolerance)
    ex = exact_grasp_range(design, args.q1, args.q2, args.foam, args.max_strain, tolerance=EXACT_TOLERANCE)
    if not given:
        lo, hi = ex.escape - 1.0, ex.escape + 1.0
    b = bisect_escape(design, args.q1, args.q2, lo, hi, tolerance=args.tolerance, foam=args.foam,
                      max_strain=args.max_strain, trials=args.trials, seed=args.seed)
    payload = {"design": design.name, "q1": args.q1, "q2": args.q2, **b.to_json(),
               "exact_escape": ex.escape, "exact_bound": ex.escape_bound,
               "difference": b.radius - ex.escape, "mujoco": mujoco.__version__}
    text = (f"cagegrasp simulate --bisect: {design.name} at q1 = {args.q1:g}, q2 = {args.q2:g} deg\n"
            f"  simulated lower end of the rigid range: {b.radius:.2f} +- {b.bound:.2f} mm "
            f"(escapes at {b.lo:.2f}, caged at {b.hi:.2f}; {b.tests} caging tests, "
            f"{b.wall_seconds:.1f} s)\n"
            f"  exact check: E = {ex.escape:.2f} +- {ex.escape_bound:.2f} mm; "
            f"difference {b.radius - ex.escape:+.2f} mm")
    emit(args, payload, text)
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    from cagegrasp.sim.simulation_settings import CAGE_SECONDS, MIN_TRIALS, TESTS

    p = sub.add_parser("simulate", help="caging and grasp tests in MuJoCo (needs the sim extra)")
    add_design_arg(p)
    add_pose_args(p)
    add_range_args(p)
    p.add_argument("--foam-stiffness", type=float, metavar="N_PER_MM",
                   help="the foam layer's stiffness at small compression (default: the design's)")
    p.add_argument("--test", choices=TESTS, default="both", help="which test (default both)")
    p.add_argument("--trials", type=int, default=MIN_TRIALS, metavar="N",
                   help=f"caging directions, at least {MIN_TRIALS} (default {MIN_TRIALS}; "
                   f"{CAGE_SECONDS:g} s each)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the random pulses")
    p.add_argument("--bisect", action="store_true",
                   help="bisect the caging test for the lower end of the rigid range")
    p.add_argument("--tolerance", type=float, default=BISECT_TOLERANCE_MM, metavar="MM",
                   help=f"width of the bisection's final bracket (default {BISECT_TOLERANCE_MM:g} mm)")
    add_json_arg(p)
    p.add_argument("--out", metavar="DIR", help="write model.xml, trajectory.csv, displacement.png")
    add_object_args(p)
    p.set_defaults(func=cmd_simulate)
