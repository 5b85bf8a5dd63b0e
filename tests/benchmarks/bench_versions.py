"""Certified ``optimize`` of this checkout against another one, interleaved (``python tests/benchmarks/bench_versions.py OTHER``).

``OTHER``: another checkout of the project with its own environment (``make
.venv/bin/.installed`` in it). Each version runs in its own processes, alternately
(``--procs N`` processes per version, default 6, the order swapped every other
time); a process warms up (one optimize per case), then times ``--rounds R``
rounds (default 3) of a cold certified ``optimize`` of every case of
bench_optimize.py (its own copy of ``CASES`` and ``clear_caches``), each round
bracketed by two speed units (speed_unit.py). It prints, per case and version, the
median time and the median of each round's time over its own units, and the ratio
of the medians. Not collected by pytest.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
from pathlib import Path

ROUNDS = r'''
import json, sys, time
sys.path.insert(0, "tests/benchmarks")
from bench_optimize import CASES, clear_caches
from speed_unit import unit
from cagegrasp.design.hand import load_design
from cagegrasp.optimize.optimizer import optimize
designs = {n: load_design(n) for n, _, _ in CASES}
for c in CASES:
    optimize(designs[c[0]], r_min=c[1], r_max=c[2])
out = {f"{c[0]} {c[1]:g}-{c[2]:g}": [] for c in CASES}
for _ in range(int(sys.argv[1])):
    u0, ts = unit(), []
    for c in CASES:
        clear_caches()
        t = time.perf_counter()
        optimize(designs[c[0]], r_min=c[1], r_max=c[2])
        ts.append(time.perf_counter() - t)
    u = 0.5 * (u0 + unit())
    for c, t in zip(CASES, ts):
        out[f"{c[0]} {c[1]:g}-{c[2]:g}"].append((t, u))
print(json.dumps(out))
'''


def _run(tree: Path, rounds: int) -> dict:
    py = tree / ".venv" / "bin" / "python"
    if not py.exists():
        raise SystemExit(f"{tree}: no .venv (run `make .venv/bin/.installed` there)")
    p = subprocess.run([str(py), "-c", ROUNDS, str(rounds)], cwd=tree, capture_output=True, text=True,
                       env=dict(os.environ, OMP_NUM_THREADS="1"))
    if p.returncode != 0:
        raise SystemExit(f"{tree}: {p.stderr.strip().splitlines()[-1] if p.stderr.strip() else p.returncode}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("other", type=Path)
    ap.add_argument("--procs", type=int, default=6)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args(argv)
    trees = [args.other.resolve(), Path(__file__).resolve().parents[2]]
    res: dict = {t: {} for t in trees}
    for k in range(args.procs):
        for t in (trees if k % 2 == 0 else trees[::-1]):
            for case, samples in _run(t, args.rounds).items():
                res[t].setdefault(case, []).extend(samples)
    med = statistics.median
    print(f"| case | {trees[0].name}: ms, units | {trees[1].name} (this checkout): ms, units | this / other (ms) |")
    print("|---|---|---|---|")
    for case in res[trees[1]]:
        a, b = res[trees[0]][case], res[trees[1]][case]
        ta, tb = med(x[0] for x in a), med(x[0] for x in b)
        print(f"| {case} | {ta * 1e3:.1f}, {med(x[0] / x[1] for x in a):,.0f} | "
              f"{tb * 1e3:.1f}, {med(x[0] / x[1] for x in b):,.0f} | {tb / ta:.2f} |")
    for t in trees:
        units = [x[1] for v in res[t].values() for x in v]
        print(f"{t}: unit median {med(units) * 1e6:.2f} us ({min(units) * 1e6:.2f}-{max(units) * 1e6:.2f})")
    return res


if __name__ == "__main__":
    main()
