"""``make bench``: every speed goal of the README measured quickly, in one table (not part of the test suite).

Each row is a goal, its figure measured in this run, the baseline it is compared
with (measured in the same run) and pass/fail. Timings are medians of at least 5
(the CLI, select_pose, optimize, the exact check, the caging test); figures in
*units* are divided by the speed unit of :func:`bench_speed.unit` (the median of
one small numpy step, measured in this process); relative figures are ratios.
The scale-out row runs one sweep per mode (``--scale-cases``, default 100 cases: the
goal's own size; 10 gives a quick look dominated by the workers' start).

``--doc PATH`` also writes the machine line and the table into ``PATH`` between the
lines ``<!-- bench-table:begin -->`` and ``<!-- bench-table:end -->`` (``make bench``
writes docs/benchmarks.md, so the table there is always a run's output).

``--full`` runs every ``bench_*.py`` script of this folder with its own defaults
instead (their 500-case runs, brute-force grids and baselines: tens of minutes).
``--skip scale`` (or ``cli``, ``optimize``, ``exact``, ``simulate``, ``codesign``) leaves a group out.
"""

from __future__ import annotations

import argparse
import os
import platform
import runpy
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
GROUPS = ("cli", "optimize", "exact", "simulate", "codesign", "scale")


def _cli() -> list[str]:
    exe = Path(sys.executable).with_name("cagegrasp")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "cagegrasp"]


def _wall(cmd: list[str], runs: int) -> float:
    """Median wall time (s) of a command run ``runs`` times (its output discarded)."""
    env = dict(os.environ, OMP_NUM_THREADS="1")
    ts = []
    for _ in range(runs):
        t0 = time.perf_counter()
        done = subprocess.run(cmd, capture_output=True, env=env, cwd="/", timeout=600)
        ts.append(time.perf_counter() - t0)
        if done.returncode not in (0, 1):
            raise SystemExit(f"{' '.join(cmd)} exited {done.returncode}: {done.stderr.decode()[-400:]}")
    return statistics.median(ts)


def cli_rows(runs: int) -> list:
    py = _wall([sys.executable, "-c", "pass"], runs)
    base = f"python -c pass: {py:.2f} s"
    cli = _cli()
    rows = []
    for what, args, goal in (("cagegrasp --help", ["--help"], 0.3),
                             ("cagegrasp designs", ["designs"], 0.3),
                             ("cagegrasp check (one pose)", ["check", "maeda2012", "--q1", "0", "--q2",
                                                             "30", "--radius", "42"], 1.0)):
        t = _wall(cli + args, runs)
        rows.append((f"{what} <= {goal:g} s", f"{t:.2f} s", base, t <= goal))
    t = _wall(cli + ["plot", "maeda2012", "--kind", "map", "--r-min", "40", "--r-max", "45", "--q1",
                     "0", "--q2", "30", "--out", "/tmp/cagegrasp-bench-map.png"], runs)
    rows.append(("plot --kind map <= 15 s", f"{t:.1f} s", base, t <= 15.0))
    return rows


def optimize_rows(reps: int) -> list:
    import bench_speed

    units = [bench_speed.unit()]
    numpy_route: dict = {}
    sel = bench_speed.select_times(50, numpy_route, units)
    opt = bench_speed.optimize_times(reps, units)
    units.append(bench_speed.unit())
    u = statistics.median(units)
    base = (f"unit {u * 1e6:.2f} us (median of {len(units)}, "
            f"{min(units) * 1e6:.2f}-{max(units) * 1e6:.2f})")
    worst_sel = max(sel, key=sel.get)
    worst_cold = max(opt, key=lambda c: opt[c][2])
    worst_ratio = max(opt, key=lambda c: opt[c][1] / opt[c][0])
    name = lambda c: f"{c[0]} {c[1]:g}-{c[2]:g}"  # noqa: E731
    s, (oc, _, ou), (rc, rf, _) = sel[worst_sel], opt[worst_cold], opt[worst_ratio]
    return [
        (f"select_pose <= 50 units (slowest of {len(sel)} cases, median of 50 calls)",
         f"{s / u:.0f} units ({s * 1e3:.2f} ms, {name(worst_sel)})",
         f"{base}; today's numpy route {numpy_route[worst_sel] * 1e3:.2f} ms "
         f"({s / numpy_route[worst_sel]:.2f}x)", s / u <= 50),
        (f"certified optimize cold <= 15,000 units (slowest of {len(opt)} cases, median of {reps} "
         "rounds, each over its own units)",
         f"{ou:.0f} units ({oc:.2f} s, {name(worst_cold)}; {oc / u:.0f} over the run's unit)", base,
         ou <= 15000),
        ("optimize: first call in a process <= 2x a later cold call (worst case)",
         f"{rf / rc:.2f}x ({name(worst_ratio)})", f"cold {rc:.2f} s", rf / rc <= 2.0),
    ]


def exact_rows(runs: int) -> list:
    import bench_exact

    out = []
    for (name, fn), goal in zip(bench_exact._cases(), (1.0, 0.2)):
        t, mib, res = bench_exact._measure(fn, "refined", runs)
        ok = t <= goal and (goal != 1.0 or mib <= 1024.0)
        out.append((f"exact check {name} <= {goal:g} s" + (", <= 1 GiB" if goal == 1.0 else ""),
                    f"{t:.2f} s, {mib:.0f} MiB, bound {res.bound:.3f} mm", "-", ok))
    return out


def simulate_rows(runs: int) -> list:
    try:
        import mujoco
    except ImportError:
        return [("caging test <= 3 s", "mujoco not installed", "-", False)]
    from cagegrasp.design.hand import load_design
    from cagegrasp.kinematics.quantities import pose_quantities
    from cagegrasp.sim.mjcf import build_hand
    from cagegrasp.sim.simulation import caging_test, find_start

    hand = load_design("maeda2012")
    caging_test(hand, 0.0, 30.0, 42.5)
    ts = []
    for _ in range(runs):
        t0 = time.perf_counter()
        c = caging_test(hand, 0.0, 30.0, 42.5)
        ts.append(time.perf_counter() - t0)
    hm = build_hand(hand, 0.0, 30.0, 42.5)
    data = mujoco.MjData(hm.model)
    start, _ = find_start(hm, data, pose_quantities(hand, 0.0, 30.0).h_open, hm.rigid)
    hm.set_ball_damping(50.0)
    raw = []
    for _ in range(runs):
        mujoco.mj_resetData(hm.model, data)
        hm.set_ball(data, start)
        hm.set_gravity((0.0, 0.0, 1.0))
        t0 = time.perf_counter()
        mujoco.mj_step(hm.model, data, nstep=int(round(32.0 / hm.model.opt.timestep)))
        raw.append(time.perf_counter() - t0)
    t, r = statistics.median(ts), statistics.median(raw)
    return [("caging test, 8 directions x 4 s, <= 3 s", f"{t:.2f} s ({'caged' if c.caged else 'NOT caged'})",
             f"physics alone {r:.2f} s ({t / r:.2f}x)", t <= 3.0)]


def codesign_rows(runs: int) -> list:
    """The README's codesign figure: three separate ranges, ``--starts 32``, in process."""
    import bench_codesign

    from cagegrasp.optimize.codesign import codesign

    label, base, bounds, kw = bench_codesign.cases()[0]
    codesign(base, bounds, starts=2, exact=False, **kw)   # the K-range solver, built once
    ts, res = [], None
    for _ in range(runs):
        t0 = time.perf_counter()
        res = codesign(base, bounds, starts=32, exact=False, **kw)
        ts.append(time.perf_counter() - t0)
    t = statistics.median(ts)
    return [(f"codesign {label}, 32 starts, in process (README figure; no goal)",
             f"{t:.1f} s, worst margin {res.margin:.3f} mm", "-", None)]


def scale_rows(cases: int, runs: int) -> list:
    import bench_scale

    rows = {r["mode"]: r for r in bench_scale.main(["--cases", str(cases), "--runs", str(runs)])}
    j2, ip, hv = rows["--jobs 2"], rows["in process"], rows[bench_scale.HALVES]
    lp = rows[bench_scale.LOOP_MODE]
    return [
        (f"sweep, {cases} cases: --jobs 2 >= 1.8x --jobs 1 (wall; rows equal)",
         f"{j2['speedup_vs_jobs1']:.2f}x ({j2['wall_s']:.1f} s)",
         f"--jobs 1 {rows['--jobs 1']['wall_s']:.1f} s", j2["speedup_vs_jobs1"] >= 1.8),
        (f"sweep, {cases} cases: CPU of --jobs 2 <= 1.1x in process",
         f"{j2['cpu_ratio']:.2f}x ({j2['cpu_s']:.1f} s)", f"in process {ip['cpu_s']:.1f} s CPU",
         j2["cpu_ratio"] <= 1.1),
        (f"sweep, {cases} cases: two in-process halves at once, no Dask (this machine's bound "
         "for 2 workers; no goal)",
         f"{hv['speedup_vs_jobs1']:.2f}x --jobs 1 ({hv['wall_s']:.1f} s), CPU {hv['cpu_ratio']:.2f}x",
         f"--jobs 2: {hv['wall_s'] / j2['wall_s']:.2f}x its wall, {j2['cpu_s'] / hv['cpu_s']:.2f}x "
         "its CPU", None),
        ("two numpy loops at once against in turn, no project code (this machine's bound for "
         "any 2 processes; no goal)",
         f"{lp['speedup']:.2f}x wall, CPU {lp['cpu_ratio']:.2f}x", "2x wall, 1x CPU on two free CPUs",
         None),
    ]


def full() -> None:
    for script in sorted(HERE.glob("bench_*.py")):
        print(f"\n=== {script.name} ===", flush=True)
        runpy.run_path(str(script), run_name="__main__")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="run every bench_*.py with its own defaults")
    ap.add_argument("--runs", type=int, default=5, help="timed runs per figure (at least 5)")
    ap.add_argument("--scale-cases", type=int, default=100)
    ap.add_argument("--doc", type=Path, help="write the table into this markdown file too")
    ap.add_argument("--skip", action="append", choices=GROUPS, default=[])
    args = ap.parse_args(argv)
    if args.full:
        full()
        return 0
    runs = max(5, args.runs)
    t_start = time.time()
    load0 = os.getloadavg()
    rows = []
    makers = {"cli": lambda: cli_rows(runs), "optimize": lambda: optimize_rows(runs),
              "exact": lambda: exact_rows(runs), "simulate": lambda: simulate_rows(runs),
              "codesign": lambda: codesign_rows(runs),
              "scale": lambda: scale_rows(args.scale_cases, runs)}
    for g in GROUPS:
        if g not in args.skip:
            print(f"measuring: {g}", file=sys.stderr, flush=True)
            rows += makers[g]()
    load1 = os.getloadavg()
    lines = [f"machine: {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
             f"load average {load0[0]:.2f} at the start, {load1[0]:.2f} at the end; medians of {runs}; "
             f"{time.strftime('%Y-%m-%d', time.gmtime())}, {time.time() - t_start:.0f} s in all", "",
             "| goal | measured | baseline (same run) | pass |", "|---|---|---|---|"]
    lines += [f"| {goal} | {got} | {base} | {'-' if ok is None else 'pass' if ok else 'FAIL'} |"
              for goal, got, base, ok in rows]
    print("\n" + "\n".join(lines))
    if args.doc is not None:
        write_doc(args.doc, lines)
    return 0


BEGIN, END = "<!-- bench-table:begin -->", "<!-- bench-table:end -->"


def write_doc(path: Path, lines: list) -> None:
    """Replace what lies between :data:`BEGIN` and :data:`END` in ``path`` with ``lines``."""
    text = path.read_text(encoding="utf-8")
    if text.count(BEGIN) != 1 or text.count(END) != 1 or text.index(BEGIN) > text.index(END):
        raise SystemExit(f"{path}: needs one {BEGIN} line before one {END} line")
    head, rest = text.split(BEGIN)
    _, tail = rest.split(END)
    path.write_text(head + BEGIN + "\n" + "\n".join(lines) + "\n" + END + tail, encoding="utf-8")


if __name__ == "__main__":
    sys.exit(main())
