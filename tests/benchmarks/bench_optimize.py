"""Benchmark of the optimiser: run as ``python tests/benchmarks/bench_optimize.py``.

For the bundled designs and a fixed set of ranges, in one run:

* ``select_pose`` fast mode (the design's pose table built first, by
  ``prepare``; its build time is printed) and exact mode (``exact=True``: the
  multistart IPOPT path, warm), medians over radii stepping through the range,
  with the largest certified gap of the fast answers and how many fell back;
* ``optimize`` cold (every per-design cache cleared first: Pinocchio model,
  design vector, grid table, the design's NLP record), first (also the
  per-structure caches: the parametric symbolic kinematics, the NLP graph and
  the IPOPT solvers shared by every design of the hand structure, i.e. the
  first call in a process), warm-design (caches kept, only the range is
  new), and cold with ``tie_break=False`` (the design margin only, SLSQP's job);
* (a) ``scipy.optimize.minimize`` SLSQP on the numeric Pinocchio path
  (``batch_quantities``) with finite differences, epigraph form, from the
  start cells of ``optimize``'s multistart (every one of them; where a grid
  cell attains the side cap, ``optimize`` itself skips the multistart and
  SLSQP's margin is its start's);
* (a') the same SLSQP doing ``optimize``'s whole job: ``max m``, then the
  lexicographic tie-break stages from the two best solutions (SLSQP+tie), with
  the lexicographic comparison of the answers (sorted margins at 1e-9 mm);
* (b) a brute-force grid at 0.5 deg and 0.5 mm on the reference path.

Each with the margin it reaches (reference path). Medians: ``select_pose`` over
50 calls, ``optimize`` over 9, SLSQP over 3 runs, each interleaved over the
design's ranges round by round (the machine is shared: a median of
consecutive calls would sample one moment). ``--quick`` uses a 1 deg /
1 mm brute-force grid and fewer repetitions. Not collected by pytest.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time

import numpy as np
from scipy.optimize import minimize

from cagegrasp.design.hand import load_design
from cagegrasp.kinematics import casadi_quantities, parametric
from cagegrasp.kinematics import hand_model as hm
from cagegrasp.kinematics.quantities import batch_quantities
from cagegrasp.optimize import global_search, nlp, pieces, select
from cagegrasp.optimize.global_search import best_cells, grid_table
from cagegrasp.optimize.optimizer import optimize
from cagegrasp.optimize.select import prepare, select_pose

SQRT3 = math.sqrt(3.0)
CASES = [("maeda2012", 40.0, 45.0), ("maeda2012", 42.5, 42.5), ("maeda2012", 50.0, 55.0),
         ("maeda2012", 60.0, 60.0), ("compact_gripper", 20.0, 20.0), ("compact_gripper", 22.0, 26.0)]


def clear_caches(structure: bool = False) -> None:
    """Clear every per-design cache (a new design); ``structure``: also the per-structure
    ones (the symbolic kinematics, NLP and solvers shared by all designs of a hand
    structure, :mod:`cagegrasp.kinematics.parametric`): the first call in a process."""
    for fn in (nlp.build_nlp, nlp.build_warm_nlp, nlp.build_lex_nlp, nlp.soft_half_lengths, global_search.grid_table,
               global_search._mode, pieces._mapped, parametric.structure, parametric.design_vector,
               casadi_quantities.symbolic_parts, hm.hand_model):
        fn.cache_clear()
    if structure:
        for fn in (nlp.nlp_problem, nlp._solver, nlp._row_solver, pieces._features):
            fn.cache_clear()
        parametric.clear_cache()


def margins_ref(design, q1, q2, f, r_min, r_max):
    b = batch_quantities(design, np.atleast_1d(q1), np.atleast_1d(q2), np.atleast_1d(f))
    M = np.vstack([r_min - b.d_tip / SQRT3, r_min - b.L / 2, r_min - (b.D / SQRT3 - b.a),
                   b.R_fit - r_max])
    return M, b


def brute_force(design, step, ranges):
    """Best margin per range on the grid (reference path), in chunks."""
    q1 = np.arange(max(design.q1_limits[0], -80), min(design.q1_limits[1], 80) + 1e-9, step)
    q2 = np.arange(design.q2_limits[0], design.q2_limits[1] + 1e-9, step)
    fo = np.arange(design.foam_bounds[0], design.foam_bounds[1] + 1e-9, step)
    Q1, Q2, F = (a.ravel() for a in np.meshgrid(q1, q2, fo, indexing="ij"))
    best = {r: -np.inf for r in ranges}
    t0 = time.perf_counter()
    for s in range(0, Q1.size, 20000):
        sl = slice(s, s + 20000)
        b = batch_quantities(design, Q1[sl], Q2[sl], F[sl])
        ok = b.applicable & b.collision_free
        for (lo, hi) in ranges:
            m = np.min([lo - b.d_tip / SQRT3, lo - b.L / 2, lo - (b.D / SQRT3 - b.a), b.R_fit - hi], axis=0)
            best[(lo, hi)] = max(best[(lo, hi)], float(np.where(ok, m, -np.inf).max()))
    return best, (time.perf_counter() - t0) / len(ranges), Q1.size


def slsqp(design, r_min, r_max, starts, tie_break: bool = False):
    """SLSQP (finite differences) on the reference path from the given start cells.

    Returns ``(best design margin, time s, sorted margins of the answer)``. With
    ``tie_break`` it does the same job as ``optimize``: after ``max m`` the two
    best solutions are refined by the lexicographic stages (the margins within
    1e-5 mm of ``m`` fixed at ``m - 1e-7``, ``m`` maximised over the others, until
    every margin is fixed), each stage an SLSQP run from the last.
    """
    cache = {}

    def evalx(x, t):
        key = tuple(np.round(x[:3], 12))
        if key not in cache:
            M, b = margins_ref(design, x[0], x[1], x[2], r_min, r_max)
            extra = [b.min_gap[0], b.min_z[0], 80 - abs(x[0] + x[1]), 80 - abs(x[0])]
            cache[key] = (M[:, 0], np.array(extra))
        M, extra = cache[key]
        return np.concatenate([M - t(x[3]), extra])

    bounds = [(max(design.q1_limits[0], -80), min(design.q1_limits[1], 80)), design.q2_limits,
              design.foam_bounds, (-1e3, 1e3)]

    def run(x0, free, floors):
        t = lambda m: np.where(free, m, floors)  # noqa: E731
        r = minimize(lambda x: -x[3], x0, method="SLSQP", bounds=bounds,
                     constraints=[{"type": "ineq", "fun": lambda x: evalx(x, t)}], options={"maxiter": 60})
        M, b = margins_ref(design, *r.x[:3], r_min, r_max)
        ok = bool(b.applicable[0] and b.collision_free[0])
        return r.x, M[:, 0], ok

    t0 = time.perf_counter()
    sols = []
    for q1, q2, f in starts:
        M, _ = margins_ref(design, q1, q2, f, r_min, r_max)
        x, M, ok = run(np.array([q1, q2, f, float(M.min())]), np.ones(4, bool), np.zeros(4))
        if ok:
            sols.append((float(M.min()), x, M))
    sols.sort(key=lambda t: -t[0])
    best = sols[0][0] if sols else -np.inf
    answers = [np.sort(M) for _, _, M in sols[:1]]
    if tie_break and sols:
        answers = []
        for _m0, x, M in [s for s in sols if s[0] >= best - 1e-6][:2]:
            free, floors = np.ones(4, bool), np.zeros(4)
            while True:
                m = float(M[free].min())
                newly = free & (M <= m + 1e-5)
                free, floors = free & ~newly, np.where(newly, m - 1e-7, floors)
                if not free.any():
                    break
                x2, M2, ok = run(np.append(x[:3], float(M[free].min())), free, floors)
                if not ok or M2.min() < best - 1e-5:
                    break
                x, M = x2, M2
            answers.append(np.sort(M))
    key = max(answers, key=lambda v: tuple(np.round(v / 1e-6))) if answers else np.full(4, np.nan)
    return best, time.perf_counter() - t0, key


def lex_compare(ours, theirs) -> str:
    """``>=`` or ``<`` by the sorted margins (at 1e-9 mm: finer than the optimiser's tie tolerance), with the first
    sorted margin that differs: its index and ours minus theirs (mm)."""
    a, b = (tuple(round(v / 1e-9) for v in x) for x in (ours, theirs))
    for i, (u, v) in enumerate(zip(a, b)):
        if u != v:
            return f"{'>=' if a >= b else '<'} (#{i + 1}: {ours[i] - theirs[i]:+.2e})"
    return ">= (equal)"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1 deg / 1 mm brute force, fewer repetitions")
    args = ap.parse_args(argv)
    reps = 3 if args.quick else 5
    opt_reps = 5 if args.quick else 9  # optimize cold, first and warm: cheap, and noisy on a shared machine
    sl_reps = 1 if args.quick else 3   # SLSQP runs (each from an empty evaluation cache)
    step = 1.0 if args.quick else 0.5
    rows, builds = [], {}
    for name in dict.fromkeys(n for n, _, _ in CASES):
        design = load_design(name)
        ranges = [(lo, hi) for n, lo, hi in CASES if n == name]
        select.selector.cache_clear()
        t = time.perf_counter()
        tab = prepare(design)
        builds[name] = (time.perf_counter() - t, tab.c.size, int(tab.exact.sum()))
        # every measurement is interleaved over the design's ranges, round by round, so
        # that each range's median samples the whole (shared, noisy) measurement period
        fs, es, gaps, fb = ({r: [] for r in ranges} for _ in range(4))
        for lo, hi in ranges:  # select_pose warm-up: fast mode and exact mode
            select_pose(design, r_min=lo, r_max=hi)
            select_pose(design, r_min=lo, r_max=hi, exact=True)
        for rnd in range(2 * reps):
            for lo, hi in ranges:
                for k in range(5 * rnd, 5 * rnd + 5):
                    shift = 0.1 * (k % 5) + 0.013 * k
                    t = time.perf_counter()
                    r = select_pose(design, r_min=lo + shift, r_max=hi + shift)
                    fs[(lo, hi)].append(time.perf_counter() - t)
                    (fb if r.gap is None else gaps)[(lo, hi)].append(r.gap)
                shift = 0.1 * (rnd % 5)
                t = time.perf_counter()
                select_pose(design, r_min=lo + shift, r_max=hi + shift, exact=True)
                es[(lo, hi)].append(time.perf_counter() - t)
        bf, bf_t, bf_n = brute_force(design, step, ranges)
        cold, first, warm, sl, lex, mcold = ({r: [] for r in ranges} for _ in range(6))
        results = {}
        for _ in range(opt_reps):
            for lo, hi in ranges:
                clear_caches()
                t = time.perf_counter()
                optimize(design, r_min=lo, r_max=hi)
                cold[(lo, hi)].append(time.perf_counter() - t)
                clear_caches(structure=True)
                t = time.perf_counter()
                optimize(design, r_min=lo, r_max=hi)
                first[(lo, hi)].append(time.perf_counter() - t)
                clear_caches()
                t = time.perf_counter()
                optimize(design, r_min=lo, r_max=hi, tie_break=False)
                mcold[(lo, hi)].append(time.perf_counter() - t)
        for _ in range(opt_reps):
            for lo, hi in ranges:
                t = time.perf_counter()
                results[(lo, hi)] = optimize(design, r_min=lo, r_max=hi)
                warm[(lo, hi)].append(time.perf_counter() - t)
        table = grid_table(design, design.max_strain)
        starts = {(lo, hi): [(table.q1[j], table.q2[j], table.foam[j])
                             for j in best_cells(table, lo, hi, design.foam_bounds)] for lo, hi in ranges}
        for _ in range(sl_reps):
            for lo, hi in ranges:
                sl[(lo, hi)].append(slsqp(design, lo, hi, starts[(lo, hi)]))
                lex[(lo, hi)].append(slsqp(design, lo, hi, starts[(lo, hi)], tie_break=True))
        med = statistics.median
        for lo, hi in ranges:
            key, res = (lo, hi), results[(lo, hi)]
            rows.append((name, lo, hi, (med(fs[key]), max(gaps[key], default=float("nan")), len(fb[key]),
                                        len(fs[key])),
                         med(es[key]), med(cold[key]), med(first[key]), med(warm[key]), res.margin,
                         med(r[1] for r in sl[key]), sl[key][0][0], len(starts[key]),
                         med(r[1] for r in lex[key]),
                         lex_compare(sorted(res.margins.values()), lex[key][0][2]), med(mcold[key]),
                         bf_t, bf[key], bf_n))
        print(f"done {name}", file=sys.stderr)
    head = ("design", "range mm", "select ms", "max gap mm", "fallback", "select exact ms",
            "opt cold ms", "opt first ms", "opt warm ms", "margin", "SLSQP margin", "grid margin",
            "d vs best", "grid s")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for (name, lo, hi, (s, gap, fb, nf), se, c, f1, w, m, st, sm, ns, lt, l2, mc, gt, gm, _gn) in rows:
        rng = f"{lo:g}" if lo == hi else f"{lo:g}-{hi:g}"
        print(f"| {name} | {rng} | {s * 1e3:.2f} | {gap:.4f} | {fb}/{nf} | {se * 1e3:.1f} | {c * 1e3:.0f} | "
              f"{f1 * 1e3:.0f} | {w * 1e3:.0f} | {m:.4f} | {sm:.4f} | {gm:.4f} | {m - max(sm, gm):+.4f} | {gt:.0f} |")
    print("\nAgainst SLSQP, like for like: SLSQP (max m) against optimize(tie_break=False) cold, "
          "SLSQP+tie against optimize cold; and SLSQP (max m) against optimize (default) cold.\n")
    head = ("design", "range mm", "SLSQP s (starts)", "opt max-m cold ms", "x", "SLSQP+tie s",
            "opt cold ms", "x", "ours vs SLSQP+tie (lexicographic)", "SLSQP / opt cold", "SLSQP / opt warm")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for (name, lo, hi, _, _, c, _, w, m, st, sm, ns, lt, l2, mc, _, _, _) in rows:
        rng = f"{lo:g}" if lo == hi else f"{lo:g}-{hi:g}"
        print(f"| {name} | {rng} | {st:.2f} ({ns}) | {mc * 1e3:.0f} | {st / mc:.1f} | {lt:.2f} | {c * 1e3:.0f} | "
              f"{lt / c:.1f} | {l2} | {st / c:.1f} | {st / w:.1f} |")
    print(f"\nbrute-force grid: {step:g} deg / {step:g} mm ({rows[-1][-1]} poses for the last design; "
          "its time is shared by the design's ranges). Targets: select <= 2 ms, optimize <= 100 ms, "
          "margin >= both baselines - 0.01 mm, >= 10x faster than SLSQP.")
    for name, (bt, n, ne) in builds.items():
        print(f"pose table of {name} (nominal foam): {n} nodes ({ne} multistart), built in {bt:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
