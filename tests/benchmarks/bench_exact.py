"""Benchmark of the exact check: coarse-to-fine against the plain full grid.

Run with ``python tests/benchmarks/bench_exact.py [--runs N] [--baseline-runs M]``.
Not collected by pytest. For each case the optimised checker (``method="refined"``)
and the plain baseline (``method="full"``: one uniform grid at the fine spacing
over the same domain, the same bound) are timed in the same run; the table gives
the median wall time of the runs, the peak traced memory of one extra run
(tracemalloc, numpy's arrays included), the bound reached and the ratios; below
it, the refined times in speed units (measured before and after the runs).

Cases: the bundled hand maeda2012 at q1 = 0, q2 = 30 deg within 0.25 mm (targets:
<= 1 s, <= 1 GiB) and the planar Section III-B formation within 0.1 mm (<= 0.2 s).
Both methods use the hand's 60-degree symmetry wedge; the baseline differs only
by having no coarse grid, no neck boxes and no supremum boxes.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import tracemalloc
from pathlib import Path

from cagegrasp.design.hand import load_design
from cagegrasp.design.planar import equilateral
from cagegrasp.kinematics.exact import exact_grasp_range, exact_grasp_range_2d

sys.path.insert(0, str(Path(__file__).resolve().parent))
from speed_unit import unit as speed_unit  # noqa: E402  (the benchmarks' shared speed unit)

MIB = 1024.0 * 1024.0
#: The baseline's memory budget (bytes). Its plain grid at 0.25 mm needs about 2.4 GiB, above
#: the check's 2 GiB default, which would refuse it (InputError); the refined method keeps
#: the default.
FULL_MAX_MEMORY = 4.0 * 1024 ** 3



def _budget(method: str) -> float | None:
    return FULL_MAX_MEMORY if method == "full" else None


def _cases():
    hand = load_design("maeda2012")
    planar = equilateral(168.0, 198.0, 600.0)
    return [
        ("3-D maeda2012 (0, 30) at 0.25 mm",
         lambda method: exact_grasp_range(hand, 0.0, 30.0, tolerance=0.25, method=method,
                                          max_memory=_budget(method))),
        ("2-D Section III-B at 0.1 mm",
         lambda method: exact_grasp_range_2d(planar, tolerance=0.1, method=method,
                                             max_memory=_budget(method))),
    ]


def _measure(fn, method: str, runs: int, warm_up: bool = True):
    if warm_up:  # imports, the cached Pinocchio model
        fn(method)
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        result = fn(method)
        times.append(time.perf_counter() - t0)
    tracemalloc.start()
    fn(method)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return statistics.median(times), peak / MIB, result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="timed runs of the optimised checker")
    ap.add_argument("--baseline-runs", type=int, default=1, help="timed runs of the baseline")
    ap.add_argument("--skip-baseline", action="store_true", help="time the optimised checker only")
    args = ap.parse_args(argv)
    unit_before = speed_unit()
    rows = []
    for name, fn in _cases():
        t_opt, m_opt, r_opt = _measure(fn, "refined", args.runs)
        row = [name, t_opt, m_opt, r_opt.bound, None, None, None]
        if not args.skip_baseline:
            t_full, m_full, r_full = _measure(fn, "full", args.baseline_runs, warm_up=False)
            row[4:] = [t_full, m_full, r_full.bound]
        rows.append((row, r_opt))
        print(f"{name}: grasp range {r_opt.grasp_range} +- {r_opt.bound:.3f} mm", flush=True)
    print()
    head = (f"{'case':36s} {'refined s':>10s} {'MiB':>8s} {'bound':>7s} | {'full s':>9s} "
            f"{'MiB':>8s} {'bound':>7s} | {'time x':>7s} {'mem x':>7s}")
    print(head)
    print("-" * len(head))
    for (name, t, m, b, tf, mf, bf), _ in rows:
        if tf is None:
            print(f"{name:36s} {t:10.3f} {m:8.1f} {b:7.3f} |")
        else:
            print(f"{name:36s} {t:10.3f} {m:8.1f} {b:7.3f} | {tf:9.2f} {mf:8.1f} {bf:7.3f} | "
                  f"{tf / t:7.1f} {mf / m:7.1f}")
    unit = statistics.median([unit_before, speed_unit()])
    print(f"\nmedian of {args.runs} runs (refined), {args.baseline_runs} (full); memory: "
          "tracemalloc peak of one run")
    print(f"speed unit {unit * 1e6:.2f} us (before {unit_before * 1e6:.2f} us); refined in units: "
          + ", ".join(f"{name.split(' at ')[0]} {t / unit:.0f}" for (name, t, *_), _ in rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
