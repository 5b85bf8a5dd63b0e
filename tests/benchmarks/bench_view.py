"""Benchmark of the 3-D view: file size and write time of ``cagegrasp view ... --pocket``.

Run with ``python tests/benchmarks/bench_view.py [--runs N]``. Not collected by
pytest. For each bundled design at (0, 30) deg with a ball in its cage (42.5 mm
for maeda2012, 21 mm for compact_gripper), the ``.html`` with ``--pocket``:
its size (target: at most 2 MB) and the median write time of ``--runs`` runs
(target: at most 5 s), against the baseline measured in the same run, the same
page without the pocket (the scene and the page alone), and in the speed unit:
the median over 3000 reps of ``np.linalg.norm(np.broadcast_to(v, (64, 3)) - w,
axis=1).max()`` (v = arange(3.), w = ones((64, 3))), measured here. The first
run of each case (Pinocchio model, imports) is not timed.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from speed_unit import unit as speed_unit  # noqa: E402  (the benchmarks' shared speed unit)

from cagegrasp.design.hand import load_design
from cagegrasp.studies.view import hand_view

CASES = (("maeda2012", 42.5), ("compact_gripper", 21.0))
MAX_BYTES, MAX_SECONDS = 2_000_000, 5.0




def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="timed runs per case (median)")
    args = ap.parse_args(argv)
    unit = speed_unit()
    ok = True
    print(f"speed unit: {unit * 1e6:.2f} us\n")
    print("| design | R (mm) | size with pocket (MB) | write with pocket (s) | without pocket (s) "
          "| ratio | with pocket (units) | targets |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    with tempfile.TemporaryDirectory() as tmp:
        for name, radius in CASES:
            design = load_design(name)
            out = Path(tmp) / f"{name}.html"
            hand_view(design, 0.0, 30.0, out, radius=radius, pocket=True)  # warm-up
            with_p, without = [], []
            for _ in range(args.runs):  # interleaved
                t0 = time.perf_counter()
                res = hand_view(design, 0.0, 30.0, out, radius=radius, pocket=True)
                with_p.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                hand_view(design, 0.0, 30.0, Path(tmp) / "plain.html", radius=radius)
                without.append(time.perf_counter() - t0)
            a, b = statistics.median(with_p), statistics.median(without)
            met = res.bytes <= MAX_BYTES and a <= MAX_SECONDS
            ok &= met
            print(f"| {name} | {radius:g} | {res.bytes / 1e6:.3f} | {a:.3f} | {b:.3f} | {a / b:.2f} "
                  f"| {a / unit:.3g} | {'met' if met else 'MISSED'} |")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
