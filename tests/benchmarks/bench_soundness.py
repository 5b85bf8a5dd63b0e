"""Benchmark of the sound soft condition: run as ``python tests/benchmarks/bench_soundness.py``.

Seeded random (design, range) cases: designs drawn around both bundled designs
(``_random_design`` of tests/test_exact.py: the base radius +-10 %, the link
lengths, thickness and width +-20 %, the foam x0.5-1.3 within its bounds, a
random max_strain), object ranges above the side cap ``L_base / 2`` (where
feasibility is plausible, as in the property test of tests/test_soft_sound.py).
For each case and each condition (``paper``: (25) with the fit condition;
``sound``: ``soft_sound`` in place of (24)), in one run:

* ``optimize(..., certify=False)`` cold (every per-design cache cleared, as
  tests/benchmarks/bench_optimize.py does): its answer, and for a feasible one
  the exact check's verdict at the default tolerance (0.25 mm): the fraction
  certified (``holds``), refuted (``fails``) or undecided;
* ``optimize(...)`` with certification (the exact check at the answer, the
  tightening and the cut loop), cold: its answer (``feasible`` means certified)
  and its time, against the uncertified call of the same case (a ratio; the
  median of the per-case ratios and the medians of both times);
* the loss of margin soundness costs: paper margin minus sound margin (mm,
  uncertified answers, and the certified sound answer's margin), over the cases
  feasible under the paper condition (medians);
* ``select_pose`` (the table built first by ``prepare``) on both bundled
  designs, each condition, medians over radii through a range, against a
  baseline measured interleaved in the same run: ``fast_quantities`` of one
  pose (the piece evaluation an answer needs).

A case whose solve raises (the solver did not converge) is counted as such.
``--cases N`` (default 500), ``--seed``. Not collected by pytest.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_optimize import clear_caches  # noqa: E402
from test_exact import _random_design  # noqa: E402

from cagegrasp.design.conditions import base_side_gap  # noqa: E402
from cagegrasp.design.hand import load_design  # noqa: E402
from cagegrasp.exceptions import NotConvergedError  # noqa: E402
from cagegrasp.kinematics.exact import exact_grasp_range  # noqa: E402
from cagegrasp.optimize import select  # noqa: E402
from cagegrasp.optimize.evaluate import fast_quantities  # noqa: E402
from cagegrasp.optimize.optimizer import optimize  # noqa: E402
from cagegrasp.optimize.select import prepare, select_pose  # noqa: E402
from cagegrasp.tolerances import EXACT_TOLERANCE  # noqa: E402

CONDITIONS = ("paper", "sound")
SELECT_CASES = [("maeda2012", 40.0, 45.0), ("compact_gripper", 21.99, 22.99)]


def make_cases(n: int, seed: int) -> list:
    """``(design, r_min, r_max)``: seeded random designs around both bundled designs."""
    rng = np.random.default_rng(seed)
    bases = [load_design("maeda2012"), load_design("compact_gripper")]
    out = []
    while len(out) < n:
        try:
            d = _random_design(rng, bases[len(out) % 2])
        except Exception:  # noqa: BLE001 (an invalid random design: draw again)
            continue
        size = d.finger_base_radius * 0.6
        lo = 0.5 * base_side_gap(d) + float(rng.uniform(0.2, 0.12 * size))
        hi = lo + float(rng.uniform(0.0, 0.08 * size))
        out.append((d, lo, hi))
    return out


def timed(fn):
    t0 = time.perf_counter()
    try:
        return fn(), time.perf_counter() - t0
    except NotConvergedError:
        return None, time.perf_counter() - t0


def _answer(res) -> dict | None:
    if res is None:
        return None
    return dict(feasible=bool(res.feasible), margin=float(res.margin), limiting=res.limiting,
                cuts=len(res.cuts), verdict=(res.certified or {}).get("verdict"))


def run_case(d, lo, hi, condition: str, timing: bool) -> dict:
    """One case under one condition (plain numbers, one JSON line).

    The uncertified answer (cold) and, for a feasible one, the exact check's verdict at
    the default tolerance. With ``timing`` (or where the uncertified sound answer is not
    certified, to see what the cut loop makes of it), also the certified answer, cold.
    """
    clear_caches()
    smooth, t_smooth = timed(lambda: optimize(d, r_min=lo, r_max=hi, condition=condition,
                                              certify=False))
    row = dict(condition=condition, t_smooth=t_smooth, smooth=_answer(smooth), verdict=None,
               t_cert=None, cert=None)
    if smooth is not None and smooth.feasible:
        ex = exact_grasp_range(d, smooth.q1, smooth.q2, smooth.foam, d.max_strain,
                               tolerance=EXACT_TOLERANCE)
        row["verdict"] = ex.verdict(lo, hi)
    if timing or (condition == "sound" and row["verdict"] not in (None, "holds")):
        clear_caches()
        cert, t_cert = timed(lambda: optimize(d, r_min=lo, r_max=hi, condition=condition,
                                              certify=True, tolerance=EXACT_TOLERANCE))
        row.update(cert=_answer(cert), t_cert=t_cert if timing else None)
    return row


def select_timing(rounds: int) -> list:
    """``(design, condition, select median, baseline median)`` (s), interleaved."""
    out = []
    for name, lo, hi in SELECT_CASES:
        design = load_design(name)
        for cond in CONDITIONS:
            select.selector.cache_clear()
            prepare(design, condition=cond)
            res = select_pose(design, r_min=lo, r_max=hi, condition=cond)
            q1, q2 = np.array([res.q1]), np.array([res.q2])
            foam = np.array([design.foam])
            t_sel, t_base = [], []
            for k in range(rounds):
                shift = 0.02 * (k % 10)
                t0 = time.perf_counter()
                select_pose(design, r_min=lo + shift, r_max=hi + shift, condition=cond)
                t_sel.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                fast_quantities(design, q1, q2, foam, design.max_strain)
                t_base.append(time.perf_counter() - t0)
            out.append((name, cond, statistics.median(t_sel), statistics.median(t_base)))
    return out


def _pct(k: int, n: int) -> str:
    return f"{k} ({100 * k / max(n, 1):.1f} %)"


def summarise(cases: list) -> None:
    """The tables (markdown) of the per-case rows ``{"paper": row, "sound": row}``."""
    n = len(cases)
    print(f"\n{n} cases (random designs around maeda2012 and compact_gripper, ranges above "
          f"the side cap); exact check at {EXACT_TOLERANCE} mm\n")
    print("| condition | feasible (smooth, certify=False) | exact: holds | exact: fails (refuted) | "
          "exact: undecided | solver failures |")
    print("|---|---|---|---|---|---|")
    for cond in CONDITIONS:
        rs = [c[cond] for c in cases]
        feas = [r for r in rs if r["smooth"] is not None and r["smooth"]["feasible"]]
        v = Counter(r["verdict"] for r in feas)
        print(f"| {cond} | {len(feas)} of {n} | {_pct(v['holds'], len(feas))} | "
              f"{_pct(v['fails'], len(feas))} | {_pct(v['undecided'], len(feas))} | "
              f"{sum(r['smooth'] is None for r in rs)} |")
    redo = [c["sound"] for c in cases if c["sound"]["verdict"] not in (None, "holds")]
    fixed = Counter((r["cert"] or {}).get("verdict") if r["cert"] and r["cert"]["feasible"]
                    else "not feasible" for r in redo)
    print(f"\nsound answers the exact check did not certify, solved again with certification "
          f"(cuts, tightening): {len(redo)}; their certified answers: {dict(fixed)}")
    pairs = [(c["paper"]["smooth"], c["sound"]["smooth"]) for c in cases
             if c["paper"]["smooth"] is not None and c["paper"]["smooth"]["feasible"]
             and c["sound"]["smooth"] is not None]
    loss = [p["margin"] - q["margin"] for p, q in pairs]
    if loss:
        print(f"\nloss of margin (paper margin - sound margin, mm, certify=False) over the "
              f"{len(loss)} cases feasible under paper: median {statistics.median(loss):.3f}, "
              f"quartiles {np.percentile(loss, 25):.3f} / {np.percentile(loss, 75):.3f}, "
              f"max {max(loss):.3f}; {sum(not q['feasible'] for _, q in pairs)} of them "
              "infeasible under sound")
        soft = [p["margin"] - q["margin"] for p, q in pairs
                if p["limiting"] in ("soft", "soft_sound") or q["limiting"] in ("soft", "soft_sound")]
        if soft:
            print(f"  of them, where a soft condition limits either answer ({len(soft)} cases): "
                  f"median {statistics.median(soft):.3f}, quartiles {np.percentile(soft, 25):.3f} / "
                  f"{np.percentile(soft, 75):.3f}, min {min(soft):.3f}, max {max(soft):.3f}")
    print("\n| condition | cases timed | optimize cold, certify=False (s) | optimize cold, "
          "certified (s) | ratio (median of per-case ratios) | certified within 0.5 s |")
    print("|---|---|---|---|---|---|")
    for cond in CONDITIONS:
        rs = [c[cond] for c in cases if c[cond]["t_cert"] is not None]
        if not rs:
            continue
        ts, tc = [r["t_smooth"] for r in rs], [r["t_cert"] for r in rs]
        ratio = [c / s for s, c in zip(ts, tc)]
        print(f"| {cond} | {len(rs)} | {statistics.median(ts):.3f} | {statistics.median(tc):.3f} | "
              f"{statistics.median(ratio):.2f} | {100 * np.mean(np.array(tc) <= 0.5):.0f} % |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=500, help="random (design, range) cases (default 500)")
    ap.add_argument("--seed", type=int, default=9, help="the cases' seed (default 9)")
    ap.add_argument("--time-every", type=int, default=5, metavar="K",
                    help="time the certified call cold on every K-th case (default 5)")
    ap.add_argument("--shard", default="0/1", metavar="I/N",
                    help="run the cases i with i %% N == I only (run N shards side by side)")
    ap.add_argument("--reverse", action="store_true",
                    help="run the shard's cases last first (a second process meeting the first "
                         "half-way; --report keeps one row per case)")
    ap.add_argument("--from", dest="first", type=int, default=0, metavar="I",
                    help="skip the cases before index I (another process's share)")
    ap.add_argument("--out", metavar="FILE.jsonl", help="write the per-case rows here")
    ap.add_argument("--report", nargs="+", metavar="FILE.jsonl",
                    help="only summarise the rows of these files (the shards of one run)")
    ap.add_argument("--select-rounds", type=int, default=50, help="select_pose calls per median")
    args = ap.parse_args(argv)
    if args.report:
        rows = [json.loads(line) for f in args.report for line in Path(f).read_text().splitlines()]
        summarise(sorted({c["case"]: c for c in rows}.values(), key=lambda c: c["case"]))
        return 0
    k, n_shards = (int(v) for v in args.shard.split("/"))
    cases = make_cases(args.cases, args.seed)
    out = open(args.out, "w") if args.out else None
    rows = []
    t0 = time.perf_counter()
    order = list(enumerate(cases))
    for i, (d, lo, hi) in (reversed(order) if args.reverse else order):
        if i % n_shards != k or i < args.first:
            continue
        timing = i % args.time_every == 0
        row = {"case": i, "design": d.name, "r_min": lo, "r_max": hi}
        row.update({cond: run_case(d, lo, hi, cond, timing) for cond in CONDITIONS})
        rows.append(row)
        if out:
            out.write(json.dumps(row) + "\n")
            out.flush()
        if len(rows) % 10 == 0:
            print(f"  {len(rows)} cases, {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    summarise(rows)
    if k == 0 and not args.reverse:
        print("\n| design | condition | select_pose median (ms) | fast_quantities of one pose (ms) "
              "| ratio |")
        print("|---|---|---|---|---|")
        for name, cond, ts, tb in select_timing(args.select_rounds):
            print(f"| {name} | {cond} | {1e3 * ts:.3f} | {1e3 * tb:.3f} | {ts / tb:.1f} |")
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
