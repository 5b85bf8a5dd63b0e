"""Benchmark of objects of any shape (docs/objects.md): the inscribed sphere, one fit, the optimiser.

Run with ``python tests/benchmarks/bench_objects.py [--runs 3]`` (about a minute on
2 shared cores). Not collected by pytest. Every time is the median of ``--runs``
runs (one fit: of 200 placements), quoted with the speed unit measured in the same
run (the median over 3000 reps of ``np.linalg.norm(np.broadcast_to(v, (64, 3)) - w,
axis=1).max()``) and as a multiple of it. Targets (issue): the inscribed sphere of a
10 000-face mesh <= 1 s (a convex one: the LP; a non-convex one: the branch and
bound); one placement's fit <= 5 ms; ``optimize --object mug``, certified, <= 3 s;
``select_pose(object=...)`` after the object is prepared <= 20 ms.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from speed_unit import unit  # noqa: E402  (the benchmarks' shared speed unit)


def median_time(fn, runs: int) -> float:
    ts = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    import trimesh

    from cagegrasp.design.hand import load_design
    from cagegrasp.design.objects import inscribed_sphere, load_object, mesh_object
    from cagegrasp.kinematics.placement import euler_zyz, fit, object_geometry, transform
    from cagegrasp.optimize import optimize, select_pose
    from cagegrasp.optimize.objects import clear_placements, prepare_object
    from cagegrasp.optimize.select import prepare

    u = unit()
    rows = []
    ell = trimesh.creation.uv_sphere(radius=1.0, count=[51, 51])  # about 10 000 faces
    ell.apply_scale((50.0, 40.0, 30.0))
    convex = mesh_object(ell.vertices, ell.faces, name="ellipsoid mesh")
    dumbbell = load_object("dumbbell")                        # 9984 faces, non-convex
    for label, obj in (("inscribed sphere, convex mesh (%d faces)" % len(convex.faces), convex),
                       ("inscribed sphere, non-convex dumbbell (%d faces)" % len(dumbbell.faces),
                        dumbbell)):
        t = median_time(lambda: inscribed_sphere(obj), args.runs)
        rows.append((label, t, 1.0))
    design = load_design("maeda2012")
    rng = np.random.default_rng(1)
    for spec in ("box:70,50,40", "mug", "dumbbell"):
        obj = load_object(spec)
        object_geometry(obj)
        fit(design, obj, np.eye(4), 0.0, 30.0)                # parts built once per pose
        Ts = [transform(euler_zyz(*rng.uniform(0, 180, 3)), rng.uniform([-10, -10, 40], [10, 10, 60]))
              for _ in range(200)]
        t = median_time(lambda: [fit(design, obj, T, 0.0, 30.0) for T in Ts], args.runs) / 200
        rows.append((f"one fit, {spec}", t, 0.005))
    optimize(design, radius=42.5)                              # build the NLP once (not counted)
    prepare_object("mug")                                      # (the mug's sphere and geometry)

    def cold(fn):
        clear_placements()                                     # the placement search counted
        return fn()
    t = median_time(lambda: cold(lambda: optimize(design, object="mug")), args.runs)
    rows.append(("optimize --object mug, certified (placements searched)", t, 3.0))
    select_pose(design, radius=40.0)                           # the pose table (not counted)
    for spec in ("can", "mug"):
        obj = prepare_object(load_object(spec))[0]
        res = select_pose(design, object=obj)
        t = median_time(lambda: cold(lambda: select_pose(design, object=obj)), args.runs)
        rows.append((f"select_pose(object={spec}) prepared, placement searched ({res.status})",
                     t, 0.020))
        clear_placements()
        prepare(design, object=obj)          # the searches run here (not counted)
        t = median_time(lambda: select_pose(design, object=obj), args.runs)
        rows.append((f"select_pose(object={spec}) after prepare(design, object=obj) "
                     "(placement re-checked at the pose)", t, 0.020))
    agreement = sphere_against_mujoco(design)
    print(f"speed unit: {u * 1e6:.2f} us (median of 3000 reps)\n")
    print("| what | median | in units | target | ok |")
    print("| --- | --- | --- | --- | --- |")
    for label, t, target in rows:
        print(f"| {label} | {t * 1e3:.2f} ms | {t / u:.0f} | {target * 1e3:g} ms | "
              f"{'yes' if t <= target else 'NO'} |")
    print("\nThe sphere's verdict against MuJoCo (maeda2012 at q1 = 0, q2 = 35 deg; the caging "
          "and grasp tests with the real shape at its placement):\n")
    print("| object | scale | r used (mm) | sphere holds | placement | MuJoCo caged | grasp test |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for row in agreement:
        print("| " + " | ".join(str(x) for x in row) + " |")


SIX = ("box:100,90,88", "cylinder:42,80", "capsule:41,40", "ellipsoid:60,45,44", "mug", "dumbbell")


def sphere_against_mujoco(design, pose=(0.0, 35.0), scales=(0.9, 1.0, 1.1)):
    """Rows (object, scale, radius, sphere verdict, placement, MuJoCo caged, grasp test) for the
    six objects (cagegrasp.sim.simulation_objects.sphere_against_mujoco)."""
    from cagegrasp.sim.simulation_objects import sphere_against_mujoco as verdicts
    return [(v.name, v.scale, f"{v.radius:.2f}", v.sphere_holds,
             "none" if v.clearance is None else f"{v.clearance:.2f} mm",
             "-" if v.caged is None else v.caged, v.grasp or "-")
            for v in verdicts(design, SIX, scales, pose)]


if __name__ == "__main__":
    main()
