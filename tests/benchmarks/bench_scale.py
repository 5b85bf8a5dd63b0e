"""Scale-out of a sweep: in process, 1 and 2 Dask workers on the same cases (``python tests/benchmarks/bench_scale.py``).

Each mode runs ``cagegrasp sweep maeda2012 --r-min 38:B:S --r-max 48`` as a
fresh process (the certified sound condition: one optimisation and one exact
check per pose class), and the table gives its wall time, the CPU seconds of
the process and every process it started (its Dask workers and the forkserver
they fork from included: this process becomes their subreaper, so each is
reaped here and counted by ``getrusage``), the rows written, and the ratios
against the in-process run of the same run. The rows of every mode must be
equal (the same cases, values and order): asserted. ``--jobs 1`` is the executor's
in-process mode (:mod:`cagegrasp.optimize.executor`: one job is no cluster), so its row
repeats the in-process one; ``--jobs 2`` is a LocalCluster of two worker processes.

A fourth mode, ``two halves at once``, runs two in-process sweeps of half
the cases each side by side (no Dask): the wall time and CPU seconds two
workers could reach on this machine, where two busy cores run each process
slower than one alone does (the hardware's share of a ratio, measured beside
Dask's). Each half pays its own start-up (imports, the grid), so that bound
still holds a cost a pool of two warm processes would not; the last two runs
of each round hold none of the project's code: :data:`LOOP` (the speed unit's
numpy step in a loop, sized to half the in-process sweep's wall time) in two
processes, one after the other and then both at once. Their ratios, wall of
the two in turn over wall of the two at once and CPU at once over CPU in turn,
are the most two processes of this kind of work get from this machine's two
CPUs (:func:`machine_bound`).

``--cases N`` (default 20; the README's scale-out figure uses 100; the step ``S`` is
0.1 mm up to 100 cases and ``10 / N`` mm above, so that every ``r_min`` stays below
``r_max``: each case its own class), ``--runs N``
(default 1: each mode is a whole sweep). ``main`` returns the rows (run_all.py's
table). Not collected by pytest.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from speed_unit import unit

HALVES = "two halves at once"
LOOP_MODE = "two numpy loops at once"  #: :func:`machine_bound`: this machine's bound for two processes
#: The modes: flags of one sweep, or None for :data:`HALVES` (the machine's bound for two workers).
MODES = (("in process", []), ("--jobs 1", ["--jobs", "1"]), ("--jobs 2", ["--jobs", "2"]), (HALVES, None))


#: One process of the speed unit's numpy step repeated ``argv[1]`` times (no project code).
LOOP = ("import sys; import numpy as np; v, w = np.arange(3.0), np.ones((64, 3)); "
        "[np.linalg.norm(np.broadcast_to(v, (64, 3)) - w, axis=1).max() for _ in range(int(sys.argv[1]))]")


def _cli() -> list[str]:
    exe = Path(sys.executable).with_name("cagegrasp")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "cagegrasp"]


def _cpu_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


PR_SET_CHILD_SUBREAPER = 36  #: prctl(2): orphaned descendants are re-parented to this process


def _become_subreaper() -> None:
    """Make every descendant of this process ours to reap (Linux), so its CPU is counted.

    A sweep with workers starts Python's forkserver, which forks the workers and
    reaps them; the command exits without waiting for the forkserver, which then
    exits on its own. Without this, that process and its workers would be orphans
    adopted by init, and ``getrusage(RUSAGE_CHILDREN)`` would miss their CPU.
    """
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) != 0:
        raise SystemExit(f"prctl(PR_SET_CHILD_SUBREAPER) failed: errno {ctypes.get_errno()}")


def _children() -> set[int]:
    """The pids of this process's children (Linux ``/proc``)."""
    out: set[int] = set()
    for task in os.listdir("/proc/self/task"):
        with open(f"/proc/self/task/{task}/children") as f:
            out.update(int(p) for p in f.read().split())
    return out


def _reap_descendants(before: set[int], timeout: float = 60.0) -> None:
    """Wait for the children that a run left and that were not ours ``before`` it (the
    forkserver, adopted by :func:`_become_subreaper`); others (an earlier benchmark's) stay."""
    deadline = time.monotonic() + timeout
    left = _children() - before
    while left:
        for pid in sorted(left):
            try:
                if os.waitpid(pid, os.WNOHANG)[0] == pid:
                    left.discard(pid)
            except ChildProcessError:
                left.discard(pid)
        if left and time.monotonic() > deadline:
            raise SystemExit(f"processes {sorted(left)} of the sweep still run after {timeout:g} s")
        time.sleep(0.05)


def _command(r_min: str, out: Path, flags: list[str]) -> list[str]:
    return _cli() + ["sweep", "maeda2012", "--r-min", r_min, "--r-max", "48", "--out", str(out)] + flags


def r_min_step(cases: int) -> float:
    """The ``r_min`` step (mm): 0.1 up to 100 cases, then ``10 / cases`` (all below 48 mm)."""
    return 0.1 if cases <= 100 else 10.0 / cases


def run_mode(flags: list[str] | None, cases: int, folder: Path, tag: str) -> tuple[float, float, list[str]]:
    """``(wall s, CPU s, rows)`` of one sweep; ``flags`` None: :data:`HALVES` (two processes)."""
    step = r_min_step(cases)
    stop = 38.0 + step * (cases - 1)
    if flags is None:  # the cases split in two, each half a sweep in process, both at once
        mid = 38.0 + step * (cases // 2)
        outs = [folder / f"{tag}-a.csv", folder / f"{tag}-b.csv"]
        cmds = [_command(f"38:{mid - step:.4f}:{step:g}", outs[0], []),
                _command(f"{mid:.4f}:{stop:.4f}:{step:g}", outs[1], [])]
    else:
        outs = [folder / f"{tag}.csv"]
        cmds = [_command(f"38:{stop:.4f}:{step:g}", outs[0], flags)]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    env.pop("DASK_SCHEDULER_ADDRESS", None)
    before = _children()
    c0, t0 = _cpu_children(), time.perf_counter()
    procs = [subprocess.Popen(c, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
             for c in cmds]
    done = [(p, *p.communicate(timeout=3600)) for p in procs]
    wall = time.perf_counter() - t0
    _reap_descendants(before)  # the forkserver and its workers: their CPU is the run's too
    cpu = _cpu_children() - c0
    for (p, _, err), cmd in zip(done, cmds):
        if p.returncode != 0:
            raise SystemExit(f"{' '.join(cmd)} failed ({p.returncode}): {err.strip()}")
    rows = [line for o in outs for line in o.read_text().splitlines() if not line.startswith("#")]
    return wall, cpu, rows


def _loops(n: int, at_once: bool) -> tuple[float, float]:
    """``(wall s, CPU s)`` of two :data:`LOOP` processes of ``n`` steps: at once, or in turn."""
    cmd = [sys.executable, "-c", LOOP, str(n)]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    c0, t0 = _cpu_children(), time.perf_counter()
    if at_once:
        procs = [subprocess.Popen(cmd, env=env) for _ in range(2)]
        codes = [p.wait(timeout=3600) for p in procs]
    else:
        codes = [subprocess.run(cmd, env=env, timeout=3600).returncode for _ in range(2)]
    if any(codes):
        raise SystemExit(f"the numpy loop failed: exit codes {codes}")
    return time.perf_counter() - t0, _cpu_children() - c0


def machine_bound(n: int) -> tuple[float, float]:
    """``(speed-up, CPU ratio)`` of two processes at once against the two in turn (:data:`LOOP`).

    The speed-up is the wall time of the two in turn over that of the two at once
    (2 on two free, equal CPUs); the CPU ratio is the CPU seconds at once over those
    in turn (1 where running side by side slows neither).
    """
    w_seq, c_seq = _loops(n, at_once=False)
    w_par, c_par = _loops(n, at_once=True)
    return w_seq / w_par, c_par / c_seq


def main(argv=None) -> list:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=20)
    ap.add_argument("--runs", type=int, default=1)
    args = ap.parse_args(argv)
    _become_subreaper()
    res = {m: [] for m, _ in MODES}
    bound = []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.runs):
            for m, flags in MODES:
                res[m].append(run_mode(flags, args.cases, Path(tmp), f"{r}-{len(res[m])}-{m[-1]}"))
            # each loop process about half the in-process sweep's wall (one step ~ one unit)
            bound.append(machine_bound(max(1000, int(res["in process"][-1][0] / 2 / unit()))))
    ref_rows = res["in process"][0][2]
    for m, runs in res.items():
        for _, _, rows in runs:
            if m == HALVES:  # two files: the same header twice, the same rows in two parts
                head, body = rows[0], [r for r in rows if r != rows[0]]
                assert head == ref_rows[0] and sorted(body) == sorted(ref_rows[1:]), \
                    f"{m}: the rows differ from the in-process run's"
            else:
                assert rows == ref_rows, f"{m}: the rows differ from the in-process run's"
    med = statistics.median
    w0, c0 = med(x[0] for x in res["in process"]), med(x[1] for x in res["in process"])
    w1 = med(x[0] for x in res["--jobs 1"])
    print(f"sweep maeda2012, {args.cases} cases (r_min 38 mm up by {r_min_step(args.cases):g} mm, r_max 48 mm), "
          f"{args.runs} run(s) per mode, {os.cpu_count()} CPUs; rows equal in every mode: yes")
    print(f"({HALVES}: two in-process sweeps of half the cases each, side by side: no Dask, so "
          "its wall and CPU are what two workers could reach on this machine)")
    head = ("mode", "wall s", "CPU s", "rows", "wall / in process", "CPU / in process",
            "speed-up vs --jobs 1")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    out = []
    for m, runs in res.items():
        w, c = med(x[0] for x in runs), med(x[1] for x in runs)
        n = len(runs[0][2]) - (2 if m == HALVES else 1)
        print(f"| {m} | {w:.1f} | {c:.1f} | {n} | {w / w0:.2f} | {c / c0:.2f} | "
              f"{w1 / w:.2f} |")
        out.append({"mode": m, "wall_s": w, "cpu_s": c, "rows": n,
                    "cpu_ratio": c / c0, "speedup_vs_jobs1": w1 / w})
    sp, cr = med(b[0] for b in bound), med(b[1] for b in bound)
    print(f"{LOOP_MODE} (no project code): {sp:.2f}x the wall of the two in turn, "
          f"{cr:.2f}x their CPU (medians of {len(bound)}; per round "
          + ", ".join(f"{b[0]:.2f}x/{b[1]:.2f}x" for b in bound) + ")")
    out.append({"mode": LOOP_MODE, "speedup": sp, "cpu_ratio": cr})
    return out


if __name__ == "__main__":
    main()
