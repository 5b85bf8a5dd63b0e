"""Design sweeps: a grid of object ranges, foam bounds and max_strain, one CSV row per case.

:func:`parse_spec` reads a flag's value (``start:stop:step``, inclusive, or a
comma list); :func:`make_cases` builds the grid; :func:`run_sweep` solves every
case not yet in the output file and appends its row, flushed, as soon as it is
solved, so an interrupted run loses no finished row and a rerun of the same
command resumes where it stopped. On resume a row that does not parse
completely or has a value outside its column's domain is dropped and solved
again (:mod:`cagegrasp.studies.sweep_file`: atomic rewrite, safe appends).

Each case is solved by :mod:`cagegrasp.studies.sweep_solver` (the optimiser, guarded
by a grid shared by all cases of one max_strain). Lengths in mm, angles in deg.
"""

from __future__ import annotations

import bisect
import csv
import itertools
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterable, Sequence

from cagegrasp.design.hand import HandDesign
from cagegrasp.exceptions import InvalidParameterError
from cagegrasp.studies.sweep_case import KEY_COLUMNS, OBJECT_COLUMNS, Case, fmt  # noqa: F401  (fmt: re-exported)
from cagegrasp.studies.sweep_file import OutputLock, RowWriter, open_output, provenance  # noqa: F401  (re-exported)
from cagegrasp.tolerances import EXACT_TOLERANCE, GRID_END_EPS

if TYPE_CHECKING:
    from cagegrasp.design.objects.inscribed import Inscribed
    from cagegrasp.design.objects.model import ObjectModel

MAX_VALUES = 100_000  #: values one flag may expand to
MAX_CASES = 1_000_000  #: cases one sweep may have
RESULT_COLUMNS = ("q1", "q2", "foam", "margin", "margin_tip", "margin_side", "margin_soft",
                  "margin_soft_sound", "margin_fit", "limiting", "feasible", "status")
EXACT_COLUMNS = ("exact_rigid_lo", "exact_rigid_hi", "exact_soft_sup", "exact_grasp_lo",
                 "exact_grasp_hi", "exact_bound", "exact_verdict")


def parse_spec(field: str, text: str) -> tuple[float, ...]:
    """The values of a sweep flag: ``start:stop:step`` (stop included when on the grid) or ``a,b,c``.

    Raises:
        InvalidParameterError: naming ``field`` for anything else (non-numbers,
            a step that is not positive, stop below start, too many values).
    """
    allowed = "must be start:stop:step (step > 0, stop >= start) or a comma list of numbers"
    s = str(text).strip()
    try:
        if ":" in s:
            parts = [float(p) for p in s.split(":")]
            if len(parts) != 3:
                raise InvalidParameterError(field, text, allowed)
            start, stop, step = parts
            if not all(math.isfinite(p) for p in parts):
                raise InvalidParameterError(field, text, "start, stop and step must be finite")
            if step <= 0:
                raise InvalidParameterError(field, text, "step must be positive")
            if stop < start:
                raise InvalidParameterError(field, text, "stop must not be less than start")
            n = int(math.floor((stop - start) / step + GRID_END_EPS)) + 1
            if n > MAX_VALUES:
                raise InvalidParameterError(field, text, f"expands to {n} values (at most {MAX_VALUES})")
            values = [round(start + k * step, 10) for k in range(n)]
        else:
            values = [float(p) for p in s.split(",") if p.strip()]
            if not values or len(values) != len(s.split(",")):
                raise InvalidParameterError(field, text, allowed)
            if not all(math.isfinite(v) for v in values):
                raise InvalidParameterError(field, text, "every value must be finite")
    except ValueError as exc:
        if isinstance(exc, InvalidParameterError):
            raise
        raise InvalidParameterError(field, text, allowed) from None
    return tuple(dict.fromkeys(values))  # unique, in the given order


def _check(field: str, values: Iterable[float], ok: Callable[[float], bool], allowed: str):
    for v in values:
        if not ok(v):
            raise InvalidParameterError(field, v, allowed)


def ordered_pairs(lows: Sequence[float], highs: Sequence[float]) -> int:
    """How many pairs ``(lo, hi)`` of the product have ``lo <= hi``, counted without building them."""
    his = sorted(highs)
    return sum(len(his) - bisect.bisect_left(his, lo) for lo in lows)


def _check_count(n: int) -> None:
    if n > MAX_CASES:
        raise InvalidParameterError("sweep", n, f"has {n} cases; at most {MAX_CASES} (counted "
                                    "before they are built)")


def foam_pairs(foam_min: Sequence[float], foam_max: Sequence[float],
               fields: tuple[str, str] = ("foam_min", "foam_max")) -> list[tuple[float, float]]:
    """The foam bounds ``(lo, hi)`` of the product with ``lo <= hi`` (mm); ``fields`` name the two inputs."""
    _check(fields[0], foam_min, lambda v: v >= 0, "foam thicknesses must be >= 0 (mm)")
    _check(fields[1], foam_max, lambda v: v >= 0, "foam thicknesses must be >= 0 (mm)")
    _check_count(ordered_pairs(foam_min, foam_max))
    pairs = [(lo, hi) for lo in foam_min for hi in foam_max if lo <= hi]
    if not pairs:
        raise InvalidParameterError(fields[0], foam_min, f"no value is at most any {fields[1]} value")
    return pairs


def fixed_foams(values: Sequence[float], field: str = "foam") -> list[tuple[float, float]]:
    """Foam bounds ``(f, f)`` that fix the foam at each of ``values`` (mm)."""
    _check(field, values, lambda v: v >= 0, "foam thicknesses must be >= 0 (mm)")
    return [(f, f) for f in values]


def make_cases(radius: Sequence[float] | None, r_min: Sequence[float] | None,
               r_max: Sequence[float] | None, foams: Sequence[tuple[float, float]],
               max_strain: Sequence[float]) -> list[Case]:
    """Every case of the grid, in a fixed order; object ranges with ``r_min > r_max`` are left out.

    Give ``radius`` (single objects) or both ``r_min`` and ``r_max`` (their
    product); ``foams`` are foam bounds (:func:`foam_pairs`; ``(f, f)`` fixes the foam).
    """
    if radius is not None:
        if r_min is not None or r_max is not None:
            raise InvalidParameterError("radius", radius, "give either radius or r_min and r_max, not both")
        _check("radius", radius, lambda v: v > 0, "radii must be positive (mm)")
        ranges = [(r, r) for r in radius]
    else:
        if r_min is None or r_max is None:
            raise InvalidParameterError("r_min/r_max", (r_min, r_max),
                                        "give radius, or both r_min and r_max")
        _check("r_min", r_min, lambda v: v > 0, "radii must be positive (mm)")
        _check("r_max", r_max, lambda v: v > 0, "radii must be positive (mm)")
        _check("max_strain", max_strain, lambda v: 0 < v <= 1, "max_strain must lie in (0, 1]")
        _check_count(ordered_pairs(r_min, r_max) * max(1, len(foams)) * len(max_strain))
        ranges = [(lo, hi) for lo in r_min for hi in r_max if lo <= hi]
        if not ranges:
            raise InvalidParameterError("r_min", r_min, "no value is at most any r_max value")
    _check("max_strain", max_strain, lambda v: 0 < v <= 1, "max_strain must lie in (0, 1]")
    _check_count(len(ranges) * len(foams) * len(max_strain))
    return [Case(lo, hi, flo, fhi, ms) for ms, (flo, fhi), (lo, hi)
            in itertools.product(max_strain, foams, ranges)]


def sweep_design(design: HandDesign, cases: Sequence[Case]) -> HandDesign:
    """The design with foam bounds spanning every case's (nominal foam clamped into them).

    One design for the whole sweep, so the optimiser builds its solver and grid
    once; each case narrows the foam to its own bounds.
    """
    lo = min(c.foam_min for c in cases)
    hi = max(c.foam_max for c in cases)
    return design.replace(foam_bounds=(lo, hi), foam=min(max(design.foam, lo), hi))


# ----------------------------------------------------------------- the output file
def columns(exact: bool, objects: bool = False) -> tuple[str, ...]:
    """The CSV header (``objects``: a sweep over objects, with :data:`OBJECT_COLUMNS`)."""
    return (KEY_COLUMNS + RESULT_COLUMNS + (EXACT_COLUMNS if exact else ())
            + (OBJECT_COLUMNS if objects else ()))


def object_radii(objects: Iterable[tuple[ObjectModel, Inscribed]]) -> tuple[float, ...]:
    """The radius each object of ``sweep --object`` is swept at: its inscribed sphere's certain
    radius ``r - bound`` (mm; ``objects``: ``(ObjectModel, Inscribed)`` pairs).

    The radius is the row's key, so two objects whose radii print alike in the CSV are
    refused (sweep them into separate files).
    """
    seen: dict = {}
    for obj, ins in objects:
        r = float(ins.best.certain)
        if not r > 0:
            raise InvalidParameterError("objects", obj.name, "its inscribed sphere has no "
                                        f"certain radius ({ins.best.radius:.3g} +- "
                                        f"{ins.best.bound:.3g} mm)")
        if fmt(r) in seen:
            raise InvalidParameterError("objects", obj.name, f"has the radius {fmt(r)} mm of "
                                        f"{seen[fmt(r)]}, the row's key: sweep them into "
                                        "separate files")
        seen[fmt(r)] = obj.name
    return tuple(float(ins.best.certain) for _, ins in objects)


def read_rows(path: str | Path) -> list[dict]:
    """The rows of a sweep CSV as dicts of strings (after its provenance line)."""
    with open(path, newline="") as f:
        first = f.readline()
        if not first.startswith("#"):
            f.seek(0)
        return list(csv.DictReader(f))


def read_provenance(path: str | Path) -> dict | None:
    """The provenance of a sweep CSV (:func:`cagegrasp.studies.sweep_file.provenance`), or None."""
    import json

    from cagegrasp.studies.sweep_file import PROVENANCE_PREFIX

    with open(path, "rb") as f:
        first = f.readline()
    if not first.startswith(PROVENANCE_PREFIX):
        return None
    return json.loads(first[len(PROVENANCE_PREFIX):])


# ----------------------------------------------------------------- running
@dataclass(frozen=True)
class SolverSpec:
    """What a worker needs to build its :class:`~cagegrasp.studies.sweep_solver.CaseSolver` (numbers)."""

    design: HandDesign
    foam_values: tuple
    exact: bool
    tolerance: float
    condition: str = "sound"
    objects: tuple = ()   #: the ObjectModels of ``sweep --object`` (empty: a sweep of radii)


@dataclass(frozen=True)
class SweepTask:
    """Cases solved together by one worker (consecutive, so of few classes)."""

    spec: SolverSpec
    cases: tuple


_SOLVERS: dict = {}   # per process: SolverSpec -> CaseSolver (built on the first task)
SOLVER_MODULE = "cagegrasp.studies.sweep_solver"  #: what a task imports (a worker's preload)


def _solver(spec: SolverSpec):
    from cagegrasp.studies.sweep_solver import CaseSolver  # SOLVER_MODULE

    if spec not in _SOLVERS:
        _SOLVERS.clear()
        _SOLVERS[spec] = CaseSolver(spec.design, spec.foam_values, exact=spec.exact,
                                    tolerance=spec.tolerance, condition=spec.condition,
                                    objects=spec.objects)
    return _SOLVERS[spec]


def solve_task(task: SweepTask) -> list[list[str]]:
    """The rows of a task's cases (runs on a worker; its solver is built once per process)."""
    solver = _solver(task.spec)
    return [solver.row(c) for c in task.cases]


TASKS_PER_WORKER = 32  #: a task has at least n // (workers * this) cases ...
#: ... and up to :data:`MIN_TASK_CASES` cases while every worker still gets this many tasks:
#: each task costs the client, the scheduler and the worker a few ms of Dask's own work.
#: 100 one-case classes on 2 workers made 100 tasks of about 0.13 s; with tasks of 6 cases
#: they make 17, and a 2-worker sweep of them took 8.7 s and 15.9 s of CPU instead of 9.4 s
#: and 17.0 s (medians of 3, alternating; a noisier first set of 3 gave 10.1 s against
#: 13.0 s). 400 cases keep their 67 tasks of 6, and a small sweep its balance (8 cases:
#: 8 tasks).
MIN_TASKS_PER_WORKER = 8
MIN_TASK_CASES = 6
MAX_TASK_CASES = 64    #: and a task at most this many cases (a message, a row batch)


def task_spans(classes: Sequence, workers: int) -> list[tuple[int, int]]:
    """``[start, stop)`` spans of the cases (sorted by class) that make a cluster's tasks.

    A task holds whole classes (a worker solves a class once: its cases share the
    pose) and at least ``n // (workers * TASKS_PER_WORKER)`` cases, raised to
    :data:`MIN_TASK_CASES` as far as every worker keeps :data:`MIN_TASKS_PER_WORKER`
    tasks, capped at :data:`MAX_TASK_CASES` (a class larger than that is split): enough
    tasks that the last one to finish leaves the other workers idle for a short time
    only, few enough that Dask's cost per task stays small.
    """
    n = len(classes)
    size = max(1, min(MAX_TASK_CASES, max(n // (workers * TASKS_PER_WORKER),
                                          min(MIN_TASK_CASES, n // (workers * MIN_TASKS_PER_WORKER)))))
    spans, start = [], 0
    for i in range(1, n + 1):
        if i == n or (i - start >= size and classes[i] != classes[i - 1]) or i - start >= MAX_TASK_CASES:
            spans.append((start, i))
            start = i
    return spans


@dataclass(frozen=True)
class SweepSummary:
    """What a sweep did: cases in the grid, skipped (already in the file), written, feasible."""

    cases: int
    skipped: int
    written: int
    feasible: int
    seconds: float
    out: str
    provenance: dict | None = None

    def to_json(self) -> dict:
        return dict(self.__dict__)


def run_sweep(design: HandDesign, cases: Sequence[Case], out: str | Path, *, jobs: int | None = None,
              scheduler: str | None = None, exact: bool = False, tolerance: float = EXACT_TOLERANCE,
              progress: bool = False, condition: str = "sound",
              scheduler_timeout: float | None = None,
              objects: Sequence[ObjectModel | str] | None = None) -> SweepSummary:
    """Solve the cases not yet in ``out`` and append one row each (flushed per row).

    Args:
        design: the hand; each case sets its foam bounds and max_strain.
        cases: from :func:`make_cases`.
        out: the CSV file (created, or resumed).
        jobs, scheduler: where the cases run (:mod:`cagegrasp.optimize.executor`: in
            process by default, a LocalCluster of ``jobs`` processes, or the Dask
            cluster at ``scheduler`` / ``DASK_SCHEDULER_ADDRESS``). The rows are
            written in the same order, with the same values, wherever they run; a
            worker that dies loses no row (its tasks are run again elsewhere).
        scheduler_timeout: how long to wait for a worker on a cluster (s, default 30).
        exact: add the exact grasp range per case (columns ``exact_*``).
        tolerance: the exact check's error bound (mm).
        progress: show a tqdm progress bar (on stderr).
        condition: ``"sound"`` (each class's optimum certified by the exact check at
            ``tolerance``; a row is feasible only where its verdict holds) or ``"paper"``.
        objects: objects of any shape (specs, files or ObjectModels; docs/objects.md), one
            per radius of ``cases`` (:func:`object_radii`, in that order). Each row then
            also has the object's placement at its pose (:data:`OBJECT_COLUMNS`) and is
            feasible only where the placement exists; when the sphere's optimum has none,
            the row is ``optimize(design, object=...)``'s answer (status ``placement``).

    The file's provenance (:func:`cagegrasp.studies.sweep_file.provenance`) must match a
    resumed file's; the file is locked while the sweep runs (a second sweep on
    it is refused); a run that writes no row leaves no file it created; a
    symlink ``out`` is followed (its target is written, the link kept).
    """
    from cagegrasp.design.validate import as_design, boolean, check_tolerance, choice
    from cagegrasp.optimize.executor import executor_spec

    design = as_design(design)
    exact, progress = boolean("exact", exact), boolean("progress", progress)
    condition = choice("condition", condition, ("sound", "paper"))
    tolerance = check_tolerance(tolerance)
    if not cases or not all(isinstance(c, Case) for c in cases):
        raise InvalidParameterError("cases", type(cases).__name__, "must be a non-empty sequence "
                                    "of Case (make_cases)")
    spec_x = executor_spec(jobs, scheduler, scheduler_timeout)
    given = Path(out)
    if given.suffix.lower() != ".csv":
        raise InvalidParameterError("out", str(given), "must end in .csv")
    out = Path(os.path.realpath(given))  # a symlink is followed: its target is the file
    if not out.parent.is_dir():
        raise InvalidParameterError("out", str(given), f"folder {out.parent} does not exist")
    prepared = ()
    if objects is not None:
        from cagegrasp.optimize.objects import prepare_object

        prepared = tuple(prepare_object(o) for o in objects)
        radii = {fmt(r) for r in object_radii(prepared)}
        if not prepared or {fmt(c.r_min) for c in cases} | {fmt(c.r_max) for c in cases} != radii:
            raise InvalidParameterError("objects", [o.name for o, _ in prepared], "the cases' "
                                        "radii must be the objects' certain radii (object_radii)")
    prov = provenance(design, condition, tolerance, exact, prepared)
    with OutputLock(out):
        existed = out.exists() and out.stat().st_size > 0
        written = [0]
        try:
            return _run_locked(design, cases, out, given, prov, spec_x, exact, tolerance, progress,
                               condition, written, tuple(o for o, _ in prepared))
        except BaseException:
            if not existed and written[0] == 0:  # nothing of this run is worth keeping
                try:
                    out.unlink()
                except OSError:
                    pass
            raise


def _run_locked(design, cases, out, given, prov, spec_x, exact, tolerance, progress, condition,
                count, objects=()) -> SweepSummary:
    """:func:`run_sweep` once the file is locked; ``count[0]`` counts the rows written."""
    from tqdm import tqdm

    from cagegrasp.optimize.executor import Executor
    from cagegrasp.studies.sweep_case import case_class, grid_foams

    header = columns(exact, bool(objects))
    done = open_output(out, header, prov)
    # cases of one class share their pose: keep them together, so a worker solves a class once
    todo = sorted((c for c in cases if c.key() not in done), key=lambda c: (case_class(c), c.key()))
    t0 = time.perf_counter()
    feasible = written = 0
    # the grid depends on every case, not on those left: a resumed run gives the same rows
    spec = SolverSpec(sweep_design(design, cases), tuple(float(f) for f in grid_foams(cases)),
                      bool(exact), float(tolerance), condition, objects)
    bar = tqdm(total=len(todo), disable=not progress, unit="case", dynamic_ncols=True)
    with RowWriter(out) as writer, Executor(spec_x, preload=(solve_task.__module__, SOLVER_MODULE)) as ex:
        spans = [(i, i + 1) for i in range(len(todo))] if ex.spec.in_process else \
            task_spans([case_class(c) for c in todo], ex.workers)
        tasks = [SweepTask(spec, tuple(todo[a:b])) for a, b in spans]
        label = lambda i: f"cases {spans[i][0] + 1}-{spans[i][1]}"  # noqa: E731
        try:
            for _, rows in ex.run(solve_task, tasks, label=label):
                for row in rows:
                    writer.writerow(row)  # one write; a failure leaves the file as before it
                    written += 1
                    count[0] = written
                    feasible += row[len(KEY_COLUMNS) + RESULT_COLUMNS.index("feasible")] == "true"
                    bar.update()
        finally:
            bar.close()
    return SweepSummary(len(cases), len(cases) - len(todo), written, feasible,
                        time.perf_counter() - t0, str(given), prov)
