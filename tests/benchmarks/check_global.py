"""Global optimality sweep: ``optimize`` against a reference grid on random ranges.

Run as ``python tests/benchmarks/check_global.py [--step DEG] [--ranges N]``. For
maeda2012, compact_gripper and a non-bundled variant of maeda2012 (other
lengths, the same structure), the reference quantities are evaluated once on a
grid of ``step`` deg and ``step`` mm over the joint limits and foam bounds; the
margins are affine in the radii, so the grid optimum of every range costs one
vectorised minimum. ``optimize`` runs with ``condition="paper"``, the condition
of the grid's margins (the sound condition's extra row is checked against the
exact check elsewhere: bench_soundness.py). Prints, over ``N`` random ranges per design (every third a
single radius), how many optima fall below the grid optimum by more than 0.01 mm
and the five worst differences. Not collected by pytest (about 2 minutes at 1 deg).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time

import numpy as np

from cagegrasp.design.hand import load_design
from cagegrasp.kinematics.quantities import batch_quantities
from cagegrasp.optimize.optimizer import optimize

SQRT3 = math.sqrt(3.0)


def variant():
    """maeda2012 with other lengths (the variant of tests/test_parametric.py)."""
    return dataclasses.replace(load_design("maeda2012"), name="variant", finger_base_radius=66.0,
                               link_lengths=(45.0, 58.0, 47.0), link_thickness=15.0,
                               link_width=30.0, foam=12.0)


def grid_terms(design, step):
    """``(g, R_fit)`` on the grid: ``margin = min(R_min - g, R_fit - R_max)`` (mm)."""
    q1 = np.arange(max(design.q1_limits[0], -80), min(design.q1_limits[1], 80) + 1e-9, step)
    q2 = np.arange(design.q2_limits[0], design.q2_limits[1] + 1e-9, step)
    fo = np.arange(design.foam_bounds[0], design.foam_bounds[1] + 1e-9, step)
    Q1, Q2, F = (a.ravel() for a in np.meshgrid(q1, q2, fo, indexing="ij"))
    gs, fits = [], []
    for s in range(0, Q1.size, 20000):
        b = batch_quantities(design, Q1[s:s + 20000], Q2[s:s + 20000], F[s:s + 20000])
        ok = b.applicable & b.collision_free
        g = np.maximum(np.maximum(b.d_tip / SQRT3, b.L / 2), b.D / SQRT3 - b.a)
        gs.append(np.where(ok, g, np.inf))
        fits.append(np.where(ok, b.R_fit, -np.inf))
    return np.concatenate(gs), np.concatenate(fits), Q1.size


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--step", type=float, default=1.0, help="grid step, deg and mm (default 1)")
    ap.add_argument("--ranges", type=int, default=40, help="random ranges per design (default 40)")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(11)
    rows = []
    for design in (load_design("maeda2012"), load_design("compact_gripper"), variant()):
        t = time.perf_counter()
        g, fit, n = grid_terms(design, args.step)
        print(f"{design.name}: {n} grid poses in {time.perf_counter() - t:.0f} s", file=sys.stderr)
        lo_max = 35.0 if design.name == "compact_gripper" else 80.0
        for k in range(args.ranges):
            lo = rng.uniform(8.0 if lo_max == 35.0 else 10.0, lo_max)
            hi = lo + (0.0 if k % 3 == 0 else rng.uniform(0.0, 8.0))
            grid = float(np.max(np.minimum(lo - g, fit - hi)))
            # the grid's margins are the paper condition's (tip, side, soft (24), fit); the
            # default sound condition adds the on-axis soft row and is lower by design
            res = optimize(design, r_min=lo, r_max=hi, condition="paper")
            rows.append((res.margin - grid, design.name, lo, hi))
    rows.sort()
    bad = sum(r[0] < -0.01 for r in rows)
    print(f"{len(rows)} ranges, grid {args.step:g} deg / {args.step:g} mm: {bad} optima below the grid "
          "optimum by more than 0.01 mm")
    for d, name, lo, hi in rows[:5]:
        print(f"  {name} {lo:.3f}-{hi:.3f} mm: optimum - grid = {d:+.2e} mm")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
