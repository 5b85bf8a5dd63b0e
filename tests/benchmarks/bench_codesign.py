"""Benchmark of ``codesign``: run as ``python tests/benchmarks/bench_codesign.py [--quick]``.

Cases (mm): three separate ranges around maeda2012's size, ``--cover 35 55 --poses 2``
(both with ``design/codesign-example.toml``), and three ranges around compact_gripper's
size with bounds around it (:data:`COMPACT_BOUNDS`).

For each case, in one run:

* ``codesign`` (``--starts 32``, in process, without and with the exact certification),
  median wall time of 3 runs; its worst margin (reference path);
* (a) ``scipy.optimize.differential_evolution`` on the same variables (the varied
  design keys, every range's (q1, q2), the cover's break points) and objective
  (the worst margin, numeric piece path ``fast_quantities`` with the sound chains; a penalty below
  -1000 mm for a pose that collides or leaves the domain, or a design that breaks
  a manufacturing constraint), ``seed=0``, ``polish=False``, :data:`DE_MAXITER` generations; its answer re-evaluated
  on the reference path (``check_pose``); one run (its wall time dwarfs the rest);
* (b) the best bundled design whose values lie in the bounds, with one shared foam:
  for each foam of a 0.5 mm scan of the bounds' foam range, every range's pose by
  ``optimize`` (foam fixed, not certified); the best worst margin.

The condition is ``optimize``'s default (``sound``) throughout.

Scale-out: ``codesign --starts 256`` and a 10,000-case sweep with ``--jobs 1``
against ``--jobs 2`` (a LocalCluster), speed-up, and the executor's round-trip
overhead per task (2,000 trivial tasks on the 2-worker cluster). The machine is
shared: the speed-up is bounded by the cores free at the time. Not collected by pytest.
"""

from __future__ import annotations

import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.optimize import differential_evolution

from cagegrasp.design.bounds import base_vector, design_at, load_bounds, parse_bounds
from cagegrasp.design.hand import bundled_designs, load_design
from cagegrasp.kinematics.quantities import check_pose
from cagegrasp.optimize.codesign import codesign, make_problem, request
from cagegrasp.optimize.evaluate import fast_quantities
from cagegrasp.optimize.optimizer import margins_of, optimize

QUICK = "--quick" in sys.argv
DE_MAXITER = 60   #: generations (population 15 x the variables): minutes per case
ROOT = Path(__file__).resolve().parents[2]
COMPACT_BOUNDS = {"finger_base_radius": [28.0, 42.0], "link_lengths": [[12.0, 24.0], [18.0, 34.0],
                  [16.0, 32.0]], "link_thickness": [10.0, 20.0], "link_width": [10.0, 20.0],
                  "foam": [2.0, 16.0]}


def cases():
    maeda = load_design("maeda2012")
    compact = load_design("compact_gripper")
    ex = load_bounds(ROOT / "design" / "codesign-example.toml", maeda)
    return [("maeda2012: 36-40, 43-47, 50-54", maeda, ex, dict(objects="36-40,43-47,50-54")),
            ("maeda2012: --cover 35 55 --poses 2", maeda, ex, dict(cover=(35.0, 55.0), poses=2)),
            ("compact: 15-17, 19-21, 23-25", compact, parse_bounds(COMPACT_BOUNDS, compact),
             dict(objects="15-17,19-21,23-25"))]


def reference_worst(base, v, ranges, poses, ms, condition) -> float:
    d = design_at(base, v)
    worst = math.inf
    for (lo, hi), (q1, q2) in zip(ranges, poses):
        try:
            r = check_pose(d, q1, q2, r_min=lo, r_max=hi, foam=d.foam, max_strain=ms,
                           condition=condition)
        except Exception:
            return -math.inf
        worst = min(worst, r.margin if r.applicable else -math.inf)
    return worst


def de_baseline(pb, maxiter: int):
    """DE on (varied V, poses, break points); returns (reference worst margin, seconds, evals)."""
    base = pb.base
    lo, hi = np.array(pb.bounds.lo), np.array(pb.bounds.hi)
    vary = np.flatnonzero(hi > lo)
    k = pb.k
    q1l = (max(base.q1_limits[0], -80.0), min(base.q1_limits[1], 80.0))
    q2l = base.q2_limits
    box = [(lo[j], hi[j]) for j in vary] + [q1l, q2l] * k
    n_cut = k - 1 if pb.cover is not None else 0
    box += [pb.cover] * n_cut if n_cut else []
    count = [0]

    def unpack(z):
        v = lo.copy()
        v[vary] = z[:vary.size]
        qs = z[vary.size:vary.size + 2 * k].reshape(k, 2)
        if pb.cover is not None:
            cuts = np.sort(z[vary.size + 2 * k:])
            ends = np.concatenate([[pb.cover[0]], cuts, [pb.cover[1]]])
            ranges = list(zip(ends[:-1], ends[1:]))
        else:
            ranges = list(pb.ranges)
        return v, qs, ranges

    def f(z):
        count[0] += 1
        v, qs, ranges = unpack(z)
        viol = max(v[4] - v[0], 0.5 * v[4] - v[1], 0.0)
        if viol > 0:
            return 1000.0 + viol
        d = design_at(base, v)
        fq = fast_quantities(d, qs[:, 0], qs[:, 1], np.full(k, d.foam), pb.max_strain,
                             chains=pb.condition == "sound")
        worst = math.inf
        for j, (a, b) in enumerate(ranges):
            if not (fq.applicable[j] and fq.collision_free[j]):
                return 1000.0 + 1.0
            worst = min(worst, min(margins_of(fq, request(pb, d, a, b), j).values()))
        return -worst

    t0 = time.perf_counter()
    res = differential_evolution(f, box, seed=0, maxiter=maxiter, polish=False, tol=1e-8)
    dt = time.perf_counter() - t0
    v, qs, ranges = unpack(res.x)
    return (reference_worst(base, v, ranges, [tuple(q) for q in qs], pb.max_strain, pb.condition),
            dt, count[0])


def bundled_baseline(pb):
    """(name, foam, worst margin) of the best bundled design in the bounds, one shared foam."""
    lo, hi = np.array(pb.bounds.lo), np.array(pb.bounds.hi)
    best = (None, None, -math.inf)
    t0 = time.perf_counter()
    for name in sorted(bundled_designs()):
        d = load_design(name)
        v = np.array(base_vector(d))
        inside = bool(np.all(v[:6] >= lo[:6] - 1e-9) and np.all(v[:6] <= hi[:6] + 1e-9))
        if not inside or d.q1_limits != pb.base.q1_limits or d.q2_limits != pb.base.q2_limits:
            continue
        flo, fhi = max(lo[6], d.foam_bounds[0]), min(hi[6], d.foam_bounds[1])
        for foam in np.arange(flo, fhi + 1e-9, 0.5):
            dd = d.replace(foam=float(foam), foam_bounds=(float(foam), float(foam)))
            # (a cover: its equal split; the break point is not a variable here)
            worst = min(optimize(dd, r_min=a, r_max=b, foam=float(foam), max_strain=pb.max_strain,
                                 tie_break=False, certify=False).margin for a, b in pb.ranges)
            if worst > best[2]:
                best = (name, float(foam), worst)
    return best, time.perf_counter() - t0


def timed(fn, n):
    out, ts = None, []
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return out, statistics.median(ts)


def main():
    rows = []
    reps = 1 if QUICK else 3
    for label, base, bounds, kw in cases():
        pb = make_problem(base, bounds, starts=32, **kw)
        codesign(base, bounds, starts=2, exact=False, **kw)   # build the K-range solver once
        res, t_cd = timed(lambda: codesign(base, bounds, starts=32, exact=False, **kw), reps)
        resx, t_cdx = timed(lambda: codesign(base, bounds, starts=32, exact=True, **kw), 1)
        de_m, t_de, n_de = de_baseline(pb, 20 if QUICK else DE_MAXITER)
        (bname, bfoam, bm), t_b = bundled_baseline(pb)
        rows.append((label, res.margin, t_cd, resx.certified, t_cdx, de_m, t_de, n_de, bname, bfoam, bm))
        print(f"{label}: codesign {res.margin:.4f} mm in {t_cd:.2f} s (certified {resx.certified}, "
              f"{t_cdx:.2f} s with the exact check); DE {de_m:.4f} mm in {t_de:.1f} s ({n_de} evaluations); "
              f"bundled {bname} foam {bfoam} -> {bm:.4f} mm", flush=True)
    print("\n| case | codesign worst margin (mm) | time (s) | certified (time with it, s) | DE worst margin (mm) | DE time (s) | DE / codesign time | best bundled, one foam (mm) |")
    print("|---|---|---|---|---|---|---|---|")
    for (label, m, t, cert, tx, dm, td, _nd, bn, bf, bm) in rows:
        print(f"| {label} | {m:.3f} | {t:.2f} | {'yes' if cert else 'no'} ({tx:.2f}) | {dm:.3f} | {td:.1f} | "
              f"{td / t:.0f}x | {bm:.3f} ({bn}, foam {bf:g}) |")
    scale_out()


def scale_out():
    from cagegrasp.optimize.executor import Executor, ExecutorSpec
    from cagegrasp.studies.sweep import make_cases, run_sweep

    base = load_design("maeda2012")
    bounds = load_bounds(ROOT / "design" / "codesign-example.toml", base)
    n = 64 if QUICK else 256
    kw = dict(cover=(35.0, 55.0), poses=2, starts=n, exact=False)
    r1, t1 = timed(lambda: codesign(base, bounds, jobs=1, **kw), 1)
    r2, t2 = timed(lambda: codesign(base, bounds, jobs=2, **kw), 1)
    assert r1.to_json()["design"] == r2.to_json()["design"], "jobs=2 gave another answer"
    print(f"\ncodesign --starts {n}: --jobs 1 {t1:.1f} s, --jobs 2 {t2:.1f} s (cluster start "
          f"included), speed-up {t1 / t2:.2f}x, same answer ({r1.margin:.4f} mm)")
    step = 0.5 if QUICK else 0.2
    rmin = [30.0 + step * i for i in range(int(20 / step) + 1)]
    rmax = [40.0 + step * i for i in range(int(20 / step) + 1)]
    cases = make_cases(None, rmin, rmax, [(0.0, 40.0)], [0.8])
    cases = cases[:10_000]
    with tempfile.TemporaryDirectory() as tmp:
        a, b = Path(tmp) / "j1.csv", Path(tmp) / "j2.csv"
        t0 = time.perf_counter()
        run_sweep(base, cases, a, jobs=1)
        s1 = time.perf_counter() - t0
        t0 = time.perf_counter()
        run_sweep(base, cases, b, jobs=2)
        s2 = time.perf_counter() - t0
        same = a.read_text() == b.read_text()
    print(f"sweep of {len(cases)} cases: --jobs 1 {s1:.1f} s, --jobs 2 {s2:.1f} s (cluster start "
          f"included), speed-up {s1 / s2:.2f}x, identical files: {same}")
    with Executor(ExecutorSpec(2)) as ex:
        list(ex.run(abs, list(range(50))))
        t0 = time.perf_counter()
        list(ex.run(abs, list(range(2000))))
        per = (time.perf_counter() - t0) / 2000
    print(f"executor overhead: {per * 1e3:.2f} ms per trivial task on a 2-worker LocalCluster")


if __name__ == "__main__":
    main()
