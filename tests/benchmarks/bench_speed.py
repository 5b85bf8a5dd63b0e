"""Speed in machine units: ``select_pose`` and certified ``optimize`` (``python tests/benchmarks/bench_speed.py``).

Every figure is a median, in seconds and in *units*: the median time, over
3000 repetitions, of ``np.linalg.norm(np.broadcast_to(v, (64, 3)) - w,
axis=1).max()`` with ``v = np.arange(3.0)``, ``w = np.ones((64, 3))``, measured
in this process and run (:func:`unit`; it is re-measured after each select_pose
case, after each optimize round and between the sections, and the median of
those measurements is used, the machine being shared).

* ``select_pose`` fast mode (the pose table built first by ``prepare``), over
  radii stepping through each case's range (the cases of bench_optimize.py),
  against the same calls by today's numpy route (the interpolated pose evaluated
  by ``fast_quantities`` instead of the compiled Function of
  :mod:`cagegrasp.optimize.pose_function`), interleaved; both answers are checked
  equal (pose, margins within 1e-9 mm). Also the compiled Function's build time;
* certified ``optimize`` (the default, ``condition="sound"``): *cold* (every
  per-design cache cleared, as bench_optimize.py's ``clear_caches``), and
  *first* (the per-structure caches too: the first call in a process), with the
  ratio first / cold of the same case.

``--reps N`` (default 5) optimize repetitions per case, ``--calls N`` (default 50)
select_pose calls per case, ``--select-only``: no optimize timings. ``main`` returns the rows (run_all.py's table).
Not collected by pytest.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_optimize import CASES, clear_caches  # noqa: E402
from speed_unit import unit  # noqa: E402  (the benchmarks' shared speed unit)

from cagegrasp.design.hand import load_design  # noqa: E402
from cagegrasp.optimize import (
    pose_function,  # noqa: E402
    select,  # noqa: E402
)
from cagegrasp.optimize.optimizer import optimize  # noqa: E402
from cagegrasp.optimize.select import prepare, select_pose  # noqa: E402


def _numpy_only(*_args):
    """A stand-in for the compiled evaluation that declines every pose: the answer then
    evaluates its interpolated pose by ``fast_quantities`` (numpy), today's route."""
    return None


def select_times(calls: int, baseline: dict | None = None, units: list | None = None) -> dict:
    """Median fast-mode ``select_pose`` time (s) per case.

    ``baseline``: filled with the median time (s) of the same calls by today's route,
    the interpolated pose evaluated by numpy (``fast_quantities``) instead of the
    compiled Function, timed interleaved with the calls (same radii, same table).
    ``units``: a speed unit is measured after each case and appended (the machine is
    shared: the unit is sampled at the load the calls saw).
    """
    out = {}
    for name in dict.fromkeys(n for n, _, _ in CASES):
        design = load_design(name)
        select.selector.cache_clear()
        prepare(design)
        sel = select.selector(design, design.max_strain)
        compiled = sel.evaluate
        for _, lo, hi in (c for c in CASES if c[0] == name):
            select_pose(design, r_min=lo, r_max=hi)
            ts, bs = [], []
            for k in range(calls):
                shift = 0.1 * (k % 5) + 0.013 * k
                t = time.perf_counter()
                a = select_pose(design, r_min=lo + shift, r_max=hi + shift)
                ts.append(time.perf_counter() - t)
                sel.evaluate = _numpy_only
                try:
                    t = time.perf_counter()
                    b = select_pose(design, r_min=lo + shift, r_max=hi + shift)
                    bs.append(time.perf_counter() - t)
                finally:
                    sel.evaluate = compiled
                if (a.q1, a.q2) != (b.q1, b.q2) or max(abs(a.margins[m] - b.margins[m])
                                                       for m in a.margins) > 1e-9:
                    raise AssertionError(f"{name} {lo}-{hi}: the two routes disagree")
            out[(name, lo, hi)] = statistics.median(ts)
            if units is not None:
                units.append(unit())
            if baseline is not None:
                baseline[(name, lo, hi)] = statistics.median(bs)
    return out


def build_time(name: str = "maeda2012") -> float:
    """Seconds to build the compiled one-pose Function (its cache cleared)."""
    pose_function._build.cache_clear()
    t = time.perf_counter()
    pose_function.pose_function(load_design(name))
    return time.perf_counter() - t


def optimize_times(reps: int, units: list | None = None) -> dict:
    """``(cold s, first s, cold units)`` per case: medians of certified ``optimize`` times, interleaved.

    Each round (every case once, first then cold) is bracketed by two speed units. A
    case's cold call follows its own first call, so its structure's NLP and solvers are
    built (the cold design of the goal); after another case's first call they would be
    another structure's, and the cold call would build part of its own (measured: 15-28 ms
    more at compact_gripper 20 and 22-26).
    ``cold units`` is the median over the rounds of the round's cold time divided by
    the mean of its own two units. The host of this machine has slow phases of a few
    seconds (units of 8 and 11-12 us alternate within one run), so a time divided by a
    unit measured minutes away can mix phases. ``units``: every unit measured here is
    appended (the run's median unit, which the other figures use).
    """
    cold = {c: [] for c in CASES}
    first = {c: [] for c in CASES}
    ratio = {c: [] for c in CASES}
    designs = {n: load_design(n) for n, _, _ in CASES}
    for c in CASES:  # warm the process (imports, the first build of the structure)
        optimize(designs[c[0]], r_min=c[1], r_max=c[2])
    for _ in range(reps):
        u0 = unit()
        times = {}
        for c in CASES:
            d = designs[c[0]]
            clear_caches(structure=True)
            t = time.perf_counter()
            optimize(d, r_min=c[1], r_max=c[2])
            first[c].append(time.perf_counter() - t)
            clear_caches()  # cold after its own first call: the case's structure and solvers built
            t = time.perf_counter()
            optimize(d, r_min=c[1], r_max=c[2])
            times[c] = time.perf_counter() - t
            cold[c].append(times[c])
        u1 = unit()
        for c in CASES:
            ratio[c].append(times[c] / (0.5 * (u0 + u1)))
        if units is not None:
            units.extend((u0, u1))
    med = statistics.median
    return {c: (med(cold[c]), med(first[c]), med(ratio[c])) for c in CASES}


def main(argv=None) -> list:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--calls", type=int, default=50)
    ap.add_argument("--select-only", action="store_true", help="skip the optimize timings")
    args = ap.parse_args(argv)
    units = [unit()]
    base: dict = {}
    sel = select_times(args.calls, base, units)
    build = build_time()
    opt = {} if args.select_only else optimize_times(args.reps, units)
    units.append(unit())
    u = statistics.median(units)
    print(f"unit: {u * 1e6:.2f} us (median of {len(units)} measurements: "
          f"{', '.join(f'{x * 1e6:.2f}' for x in units)}); OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS')}; "
          f"compiled one-pose Function built in {build:.2f} s")
    head = ("design", "range mm", "select ms", "select units", "numpy-route ms",
            "numpy-route units", "select / numpy route", "opt cold ms", "opt cold units (per round)",
            "opt first ms", "first / cold")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    rows = []
    for c in CASES:
        s = sel[c]
        oc, of, ou = opt.get(c, (float("nan"),) * 3)
        rng = f"{c[1]:g}" if c[1] == c[2] else f"{c[1]:g}-{c[2]:g}"
        print(f"| {c[0]} | {rng} | {s * 1e3:.3f} | {s / u:.1f} | {base[c] * 1e3:.2f} | "
              f"{base[c] / u:.0f} | {s / base[c]:.3f} | {oc * 1e3:.0f} | {ou:.0f} | "
              f"{of * 1e3:.0f} | {of / oc:.2f} |")
        rows.append({"case": c, "select_s": s, "cold_s": oc, "first_s": of, "cold_units": ou, "unit_s": u,
                     "numpy_route_s": base[c]})
    return rows


if __name__ == "__main__":
    main()
