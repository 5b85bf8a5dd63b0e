"""Study of the physics check: MuJoCo against the exact check, and the caging test's speed.

Run with ``python tests/benchmarks/bench_simulate.py [--poses 20] [--cases 50] [--runs 5]``
(about 3 minutes on 2 shared cores). Not collected by pytest. Three tables, in
Markdown (the README shows them):

1. **Escape radius.** On ``--poses`` poses (the bundled designs maeda2012 and
   compact_gripper, and random designs: every length of a bundled design
   scaled by a seeded factor in [0.85, 1.15]; random poses within the limits;
   kept if collision-free with a cage pocket), the simulated escape radius
   (:func:`cagegrasp.sim.simulation.bisect_escape` to 0.1 mm, from the bracket
   ``E +- 1 mm``) against the exact check's lower end ``E`` of the rigid range and
   its bound (tolerance 0.25 mm). Target: ``|sim - E| <= bound + 0.5 mm``.
2. **Grasp test.** On ``--cases`` random (pose, radius) cases from the same poses,
   radius uniform in ``[lo - 3, hi + 3]`` around the exact grasp range
   ``(lo, hi]``, the grasp test's status against the certified verdict
   (``ExactResult.verdict``), with the caging test beside it. Target: where the
   verdict is ``holds`` the grasp test holds in every direction.
3. **Speed.** One caging test (8 directions, 4 s simulated each) at maeda2012
   (0, 30), R = 42.5 mm (caged, so every direction runs its full 4 s): the
   median wall time of ``--runs`` runs against two baselines measured in the
   same run: the same 32 s of stepping as one ``mj_step(nstep=32000)`` call
   (the physics alone), and the same test stepped one ``mj_step`` per Python
   call (the plain loop).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import mujoco
import numpy as np

from cagegrasp.design.hand import load_design
from cagegrasp.exceptions import InputError
from cagegrasp.kinematics.exact import exact_grasp_range
from cagegrasp.kinematics.quantities import pose_quantities
from cagegrasp.sim.mjcf import build_hand
from cagegrasp.sim.simulation import bisect_escape, caging_test, find_start, grasp_test

SCALED = ("finger_base_radius", "link_thickness", "link_width", "foam")


def random_design(base, rng, k):
    """``base`` with its lengths scaled by seeded factors in [0.85, 1.15] (None if invalid)."""
    f = lambda: float(rng.uniform(0.85, 1.15))  # noqa: E731
    changes = {key: getattr(base, key) * f() for key in SCALED}
    changes["link_lengths"] = tuple(v * f() for v in base.link_lengths)
    changes["palm_plate_radius"] = max(base.palm_plate_radius, changes["finger_base_radius"])
    lo, hi = base.foam_bounds
    changes["foam"] = min(max(changes["foam"], lo), hi)
    try:
        return base.replace(name=f"random{k}-{base.name}", **changes)
    except InputError:
        return None


def poses(n, rng):
    """``n`` (design, q1, q2, exact) with a cage pocket: bundled first, then random designs."""
    bundled = [load_design("maeda2012"), load_design("compact_gripper")]
    out, k = [], 0
    candidates = [(bundled[0], 0.0, 30.0)]
    while len(out) < n:
        if candidates:
            design, q1, q2 = candidates.pop()
        else:
            base = bundled[k % 2]
            design = base if k < n // 2 else random_design(base, rng, k)
            k += 1
            if design is None:
                continue
            q1 = float(rng.uniform(*design.q1_limits))
            q2 = float(rng.uniform(*design.q2_limits))
        try:
            pose_quantities(design, q1, q2)
            ex = exact_grasp_range(design, q1, q2, tolerance=0.25)
        except InputError:
            continue
        if ex.pocket and ex.rigid_range is not None and ex.fit - ex.escape > 2.0:
            out.append((design, q1, q2, ex))
    return out


def escape_table(cases):
    rows, ok = [], 0
    print("| design | q1 | q2 | exact E (mm) | bound | simulated (mm) | sim - E | within bound + 0.5 |")
    print("|---|---:|---:|---:|---:|---:|---:|:---:|")
    for design, q1, q2, ex in cases:
        b = bisect_escape(design, q1, q2, ex.escape - 1.0, ex.escape + 1.0, tolerance=0.1)
        diff = b.radius - ex.escape
        good = abs(diff) <= ex.escape_bound + 0.5
        ok += good
        rows.append(diff)
        print(f"| {design.name} | {q1:.1f} | {q2:.1f} | {ex.escape:.2f} | {ex.escape_bound:.2f} | "
              f"{b.radius:.2f} +- {b.bound:.2f} | {diff:+.2f} | {'yes' if good else 'NO'} |", flush=True)
    d = np.abs(rows)
    print(f"\n{ok}/{len(cases)} within the exact bound + 0.5 mm; |sim - E| median {np.median(d):.2f}, "
          f"max {d.max():.2f} mm\n")


def grasp_table(cases, n, rng):
    counts, agree, n_holds, held_holds = {}, 0, 0, 0
    print("| design | q1 | q2 | R (mm) | exact grasp range (mm) | certified | grasp test | "
          "caging test | agree |")
    print("|---|---:|---:|---:|---|---|---|---|:---:|")
    for k in range(n):
        design, q1, q2, ex = cases[k % len(cases)]
        r = float(rng.uniform(ex.lo - 3.0, ex.hi + 3.0))
        verdict = ex.verdict(r)
        g = grasp_test(design, q1, q2, r)
        c = caging_test(design, q1, q2, r)
        cage = "caged" if c.caged else ("no fit" if not c.fits else f"escapes {c.escapes}/8")
        both = g.grasped and c.caged
        if verdict == "holds":
            n_holds += 1
            held_holds += g.grasped
        good = {"holds": both, "fails": not both, "undecided": None}[verdict]
        agree += bool(good)
        counts[(verdict, g.status)] = counts.get((verdict, g.status), 0) + 1
        print(f"| {design.name} | {q1:.1f} | {q2:.1f} | {r:.2f} | ({ex.lo:.2f}, {ex.hi:.2f}] +- "
              f"{max(ex.lo_bound, ex.fit_bound):.2f} | {verdict} | {g.status} | {cage} | "
              f"{'-' if good is None else ('yes' if good else 'NO')} |", flush=True)
    decided = sum(v for (verdict, _), v in counts.items() if verdict != "undecided")
    print(f"\nverdict holds: grasp test grasped {held_holds}/{n_holds}; caging-based grasp "
          f"(caged and grasped) agrees with the certified verdict in {agree}/{decided} decided cases")
    print("\n| certified | grasp test status | cases |\n|---|---|---:|")
    for (verdict, status), v in sorted(counts.items()):
        print(f"| {verdict} | {status} | {v} |")
    print()


def speed_table(runs):
    hand = load_design("maeda2012")
    caging_test(hand, 0.0, 30.0, 42.5)  # warm-up: imports, the URDF parser
    t_test = []
    for _ in range(runs):
        t0 = time.perf_counter()
        c = caging_test(hand, 0.0, 30.0, 42.5)
        t_test.append(time.perf_counter() - t0)
    assert c.caged and c.sim_seconds >= 32.0
    hm = build_hand(hand, 0.0, 30.0, 42.5)
    data = mujoco.MjData(hm.model)
    start, _ = find_start(hm, data, pose_quantities(hand, 0.0, 30.0).h_open, hm.rigid)
    hm.set_ball_damping(50.0)
    steps = int(round(32.0 / hm.model.opt.timestep))
    t_raw, t_loop = [], []
    for _ in range(runs):
        mujoco.mj_resetData(hm.model, data)
        hm.set_ball(data, start)
        hm.set_gravity((0.0, 0.0, 1.0))
        t0 = time.perf_counter()
        mujoco.mj_step(hm.model, data, nstep=steps)
        t_raw.append(time.perf_counter() - t0)
    for _ in range(max(1, runs // 2)):
        t0 = time.perf_counter()
        for _d in range(8):
            mujoco.mj_resetData(hm.model, data)
            hm.set_ball(data, start)
            hm.set_gravity((0.0, 0.0, 1.0))
            for _s in range(steps // 8):
                mujoco.mj_step(hm.model, data)
                p = hm.ball_position(data)
                if np.hypot(p[0], p[1]) > hm.extent[0] + 42.5:
                    break
        t_loop.append(time.perf_counter() - t0)
    g_times = []
    for _ in range(max(1, runs // 2)):
        t0 = time.perf_counter()
        grasp_test(hand, 0.0, 30.0, 42.5)
        g_times.append(time.perf_counter() - t0)
    m_test, m_raw, m_loop = map(statistics.median, (t_test, t_raw, t_loop))
    print("| what (maeda2012, q1 0, q2 30, R 42.5 mm) | simulated | wall, median (s) | vs caging test |")
    print("|---|---:|---:|---:|")
    print(f"| caging test, 8 directions x 4 s (target <= 3 s) | 32 s | {m_test:.3f} | 1.0 |")
    print(f"| baseline: the physics alone, one mj_step(nstep) call | 32 s | {m_raw:.3f} | "
          f"{m_raw / m_test:.2f} |")
    print(f"| baseline: one mj_step per Python call | 32 s | {m_loop:.3f} | {m_loop / m_test:.2f} |")
    print(f"| grasp test, closing + 6 directions x (2 s + 1 s shake) | 20 s | "
          f"{statistics.median(g_times):.3f} | {statistics.median(g_times) / m_test:.2f} |")
    print(f"\nmedians of {runs} runs (caging, physics alone) and {max(1, runs // 2)} "
          f"(plain loop, grasp); MuJoCo {mujoco.__version__}\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=20, help="poses of the escape table (>= 20)")
    ap.add_argument("--cases", type=int, default=50, help="random (pose, radius) grasp cases (>= 50)")
    ap.add_argument("--runs", type=int, default=5, help="timed runs of the caging test")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--skip", choices=("escape", "grasp", "speed"), action="append", default=[])
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    if "speed" not in args.skip:
        speed_table(args.runs)
    cases = poses(args.poses, rng) if {"escape", "grasp"} - set(args.skip) else []
    if "escape" not in args.skip:
        escape_table(cases)
    if "grasp" not in args.skip:
        grasp_table(cases, args.cases, rng)
    print(f"total {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
