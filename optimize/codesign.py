"""``codesign``: the hand's dimensions and ONE foam for a set of object ranges.

Problem (mm; the rows of ``optimize``, docs/geometry.md section 5, with the
design vector as variables; :mod:`~cagegrasp.optimize.codesign_nlp`)::

    max t   over V = (rho0, l0, l1, l2, thickness, width, foam) in the bounds,
                 and per object range k its pose (q1_k, q2_k)
    s.t.    margin_j(V, q_k, foam; R_min_k, R_max_k) >= t   for every range k and
            margin j in tip, side, soft, fit; every collision, domain and joint-limit
            row per pose; link_thickness <= rho0, l0 >= thickness / 2.

The ranges are given (``objects``), or a *cover*: ``P`` contiguous ranges
whose break points are variables, jointly covering ``[R_lo, R_hi]``.

Global search: a scrambled Sobol sample over the varied keys (the base design,
clipped into the bounds, is start 0). Each start (:func:`run_start`, one task
of :mod:`~cagegrasp.optimize.executor`) solves every range at the sampled design
with the foam fixed (``optimize``'s search), which is a candidate by itself and
the start of the joint IPOPT solve in those structures (modes); a converged
joint solution whose piece evaluation disagrees with its ``t`` (a range changed
its structure) is solved again in the modes found there (at most
:data:`ROUNDS` solves). The candidates of every start are ranked by their
evaluated worst margin (ties: start order), so the answer does not depend on
the number of workers or the order they finish in.

The best candidate's design is then *polished* and *certified*: each range's
pose is ``optimize``'s at that design with the foam fixed (the joint solve only
needs every range at ``t``; the polish gives each its best pose), the margins
are the reference path's (:func:`cagegrasp.kinematics.quantities.check_pose`),
and every pose gets its exact grasp range
(:func:`cagegrasp.kinematics.exact.exact_grasp_range`) and the verdict for its
object range. A candidate the reference does not confirm (worst margin below
the candidate's by more than :data:`AGREE`) is set aside for the next one.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Mapping

import numpy as np

from cagegrasp.design.bounds import VECTOR_KEYS, DesignBounds, base_vector, design_at
from cagegrasp.design.conditions import CONDITIONS, DEFAULT_CONDITION, slots
from cagegrasp.design.hand import HandDesign, check_max_strain
from cagegrasp.design.validate import MAX_LENGTH_MM, RADIUS_FACTOR, as_design, boolean, choice, integer, length, real
from cagegrasp.exceptions import CagegraspError, InvalidParameterError, NotConvergedError
from cagegrasp.kinematics.quantities import check_pose
from cagegrasp.optimize.codesign_nlp import pack_start, solve_joint
from cagegrasp.optimize.evaluate import fast_quantities
from cagegrasp.optimize.global_search import mode_of
from cagegrasp.optimize.optimizer import margins_of, optimize, search
from cagegrasp.optimize.problem import Request
from cagegrasp.optimize.result import summarise
from cagegrasp.tolerances import AGREE, AT_BOUND_REL, EXACT_TOLERANCE

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from cagegrasp.optimize.evaluate import FastQuantities

ROUNDS = 3         #: joint solves per start (a re-solve per structure change)
MAX_RANGES = 12    #: object ranges (or cover poses) one problem may have
MAX_STARTS = 4096
#: Candidates polished at most, best first, before the search gives up: each polish is one
#: ``optimize`` per range at the candidate's design, so this bounds the answer's cost when the
#: reference path refutes the best candidates (a refuted candidate is skipped, the next tried).
POLISH_CANDIDATES = 64


# ----------------------------------------------------------------- the problem
@dataclass(frozen=True)
class CodesignProblem:
    """A validated co-design problem (module docstring); numbers only (sent to workers).

    ``ranges``: the object ranges ``((R_min, R_max), ...)`` (mm) for ``objects``,
    or the cover's initial equal split; ``cover``: ``(R_lo, R_hi)`` or None.
    """

    base: HandDesign
    bounds: DesignBounds
    ranges: tuple
    cover: tuple | None
    max_strain: float
    condition: str
    starts: int
    seed: int
    tolerance: float

    @property
    def k(self) -> int:
        return len(self.ranges)


def parse_objects(spec: str, field_name: str = "objects") -> tuple[tuple[float, float], ...]:
    """``"20-25,30,40-45"`` -> ``((20, 25), (30, 30), (40, 45))`` (mm)."""
    allowed = "must be radius ranges such as 20-25,30,40-45 (mm)"
    out = []
    for item in str(spec).split(","):
        item = item.strip()
        if not item:
            raise InvalidParameterError(field_name, spec, allowed)
        parts = item.split("-")
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            raise InvalidParameterError(field_name, spec, allowed) from None
        if len(vals) not in (1, 2) or not all(math.isfinite(v) and v > 0 for v in vals):
            raise InvalidParameterError(field_name, item, allowed + ", each radius positive")
        lo, hi = vals[0], vals[-1]
        if lo > hi:
            raise InvalidParameterError(field_name, item, "a range's min must not exceed its max")
        out.append((lo, hi))
    return tuple(out)


def make_problem(base: HandDesign, bounds: DesignBounds, *,
                 objects: Sequence[tuple[float, float]] | str | None = None,
                 cover: tuple[float, float] | None = None, poses: int | None = None,
                 max_strain: float | None = None, condition: str | None = None,
                 starts: int = 32, seed: int = 0, tolerance: float = EXACT_TOLERANCE) -> CodesignProblem:
    """Validate the inputs into a :class:`CodesignProblem`.

    Args:
        objects: radius ranges ``[(R_min, R_max), ...]`` or a spec string (:func:`parse_objects`).
        cover: ``(R_lo, R_hi)``, with ``poses`` contiguous ranges.
        condition: ``"sound"`` (default, as ``optimize``: tip, side, ``soft_sound``, fit)
            or ``"paper"`` (tip, side, (24) at ``h_star``, fit).
        starts: multistart size; seed: the Sobol scramble's seed.
        tolerance: the exact check's error bound (mm).
    """
    base = as_design(base, "base")
    if isinstance(bounds, Mapping):
        from cagegrasp.design.bounds import parse_bounds

        bounds = parse_bounds(bounds, base)
    if not isinstance(bounds, DesignBounds):
        raise InvalidParameterError("bounds", bounds, "must be DesignBounds (load_bounds, "
                                    f"parse_bounds) or a mapping of them, not {type(bounds).__name__}")
    if (objects is None) == (cover is None):
        raise InvalidParameterError("objects", objects, "give the objects or a cover, not both or neither")
    limit = _max_radius(base, bounds)
    radius = lambda f, v: length(f, v, limit, f"{RADIUS_FACTOR:g} times the largest hand the "  # noqa: E731
                                 "bounds allow")
    if objects is not None:
        if poses is not None:
            raise InvalidParameterError("poses", poses, "only with a cover")
        ranges = parse_objects(objects, "objects") if isinstance(objects, str) else _ranges(objects)
        ranges = tuple((radius("objects", lo), radius("objects", hi)) for lo, hi in ranges)
        for lo, hi in ranges:
            if lo > hi:
                raise InvalidParameterError("objects", [lo, hi], "a range's min must not exceed its max")
        cov = None
    else:
        if not isinstance(cover, (list, tuple, np.ndarray)) or len(cover) != 2:
            raise InvalidParameterError("cover", cover, "must be (R_LO, R_HI) (mm)")
        lo, hi = radius("cover", cover[0]), radius("cover", cover[1])
        if lo >= hi:
            raise InvalidParameterError("cover", [lo, hi], "R_LO must be below R_HI")
        poses = integer("poses", poses, 1, MAX_RANGES)
        cuts = np.linspace(lo, hi, poses + 1)
        ranges = tuple((float(a), float(b)) for a, b in zip(cuts[:-1], cuts[1:]))
        cov = (lo, hi)
    if not 1 <= len(ranges) <= MAX_RANGES:
        raise InvalidParameterError("objects", len(ranges), f"between 1 and {MAX_RANGES} ranges")
    ms = base.max_strain if max_strain is None else check_max_strain(max_strain)
    cond = choice("condition", DEFAULT_CONDITION if condition is None else condition,
                  tuple(CONDITIONS))
    starts = integer("starts", starts, 1, MAX_STARTS)
    seed = integer("seed", seed, 0, 2 ** 63 - 1)
    from cagegrasp.design.validate import check_tolerance

    tol = check_tolerance(tolerance)  # the exact check's own bounds, before any search
    return CodesignProblem(base, bounds, ranges, cov, ms, cond, starts, seed, tol)


def _max_radius(base: HandDesign, bounds: DesignBounds) -> float:
    """The largest object radius (mm) a problem accepts: RADIUS_FACTOR x the largest hand
    the bounds allow (:func:`cagegrasp.design.validate.hand_size` at every upper bound)."""
    hi = dict(zip(VECTOR_KEYS, bounds.hi))
    reach = (hi["finger_base_radius"] + hi["link_lengths[0]"] + hi["link_lengths[1]"]
             + hi["link_lengths[2]"] + hi["link_thickness"] + max(hi["foam"], base.foam_bounds[1]))
    return min(MAX_LENGTH_MM, RADIUS_FACTOR * max(base.palm_plate_radius, reach))


def _ranges(objects) -> tuple:
    """Object ranges from a sequence of pairs ``(R_min, R_max)`` or single radii (mm)."""
    allowed = "must be a sequence of radius ranges (R_min, R_max) or radii (mm), or a spec string"
    if not isinstance(objects, (list, tuple, np.ndarray)):
        raise InvalidParameterError("objects", objects, f"{allowed}, not {type(objects).__name__}")
    out = []
    for item in objects:
        if isinstance(item, (list, tuple, np.ndarray)):
            if len(item) != 2:
                raise InvalidParameterError("objects", item, "a range is a pair (R_min, R_max) (mm)")
            out.append((real("objects", item[0]), real("objects", item[1])))
        else:
            r = real("objects", item)
            out.append((r, r))
    if len(out) > MAX_RANGES:
        raise InvalidParameterError("objects", len(out), f"between 1 and {MAX_RANGES} ranges")
    return tuple(out)


def start_vectors(problem: CodesignProblem) -> list[tuple[float, ...]]:
    """The starts' design vectors: the base clipped into the bounds, then a scrambled Sobol
    sample over the varied keys (deterministic in ``seed``), each made to meet the
    manufacturing constraints (:func:`feasible_vector`)."""
    lo, hi = np.array(problem.bounds.lo), np.array(problem.bounds.hi)
    vary = np.flatnonzero(hi > lo)
    out = [feasible_vector(np.clip(base_vector(problem.base), lo, hi), lo, hi)]
    if vary.size == 0 or problem.starts == 1:
        return out
    from scipy.stats import qmc

    with warnings.catch_warnings():  # a sample size that is not a power of 2
        warnings.simplefilter("ignore")
        u = qmc.Sobol(d=vary.size, scramble=True, seed=problem.seed).random(problem.starts - 1)
    for row in u:
        v = lo.copy()
        v[vary] = lo[vary] + row * (hi[vary] - lo[vary])
        out.append(feasible_vector(v, lo, hi))
    return out


def feasible_vector(v: Sequence[float] | np.ndarray, lo: Sequence[float] | np.ndarray,
                    hi: Sequence[float] | np.ndarray) -> tuple[float, ...]:
    """``v`` moved to meet ``thickness <= rho0`` and ``l0 >= thickness / 2`` within the bounds."""
    v = np.array(v, float)
    v[4] = min(v[4], v[0])
    v[1] = max(v[1], 0.5 * v[4])
    if v[1] > hi[1]:
        v[1] = hi[1]
        v[4] = min(v[4], 2.0 * v[1])
    v[4] = max(v[4], lo[4])
    return tuple(float(x) for x in np.clip(v, lo, hi))


# ----------------------------------------------------------------- one start
@dataclass(frozen=True)
class StartTask:
    """One multistart task (numbers only)."""

    problem: CodesignProblem
    index: int
    v: tuple


@dataclass(frozen=True)
class Candidate:
    """A design with its ranges and poses, and its worst margin by the piece evaluation (mm, deg)."""

    value: float
    v: tuple
    ranges: tuple
    poses: tuple
    start: int
    source: str          # "joint" (a converged joint IPOPT solve) or "sample" (per-range optima)
    t: float             # the NLP's t (joint) or the evaluated value (sample)
    iterations: int


@dataclass(frozen=True)
class StartOutcome:
    candidates: tuple
    solves: int
    converged: int
    iterations: int
    statuses: tuple


def request(problem: CodesignProblem, design: HandDesign, lo: float, hi: float) -> Request:
    """The single-range request of one object range at a design, the foam fixed."""
    return Request(design, lo, hi, (design.foam, design.foam), problem.max_strain, problem.condition)


def evaluate(problem: CodesignProblem, v: Sequence[float] | np.ndarray, ranges: Sequence[tuple[float, float]],
             poses: Sequence[tuple[float, float]]) -> tuple[float, list[dict], FastQuantities]:
    """``(worst margin, per-range margin slots, fast quantities)`` by the piece evaluation
    (the condition's four margins); the worst margin ``-inf`` if a pose collides or is
    outside the domain."""
    design = design_at(problem.base, v)
    q1 = np.array([p[0] for p in poses])
    q2 = np.array([p[1] for p in poses])
    fq = fast_quantities(design, q1, q2, np.full(len(poses), design.foam), problem.max_strain,
                         chains=problem.condition == "sound")
    out, worst = [], math.inf
    for j, (lo, hi) in enumerate(ranges):
        m = margins_of(fq, request(problem, design, lo, hi), j)
        ok = bool(fq.applicable[j] and fq.collision_free[j])
        out.append(m)
        worst = min(worst, min(m.values()) if ok else -math.inf)
    return worst, out, fq


def run_start(task: StartTask) -> StartOutcome:
    """One start (module docstring): the sampled design's per-range optima, then the joint
    solves. Runs on a worker; every solver it uses is built once per process."""
    pb = task.problem
    design = design_at(pb.base, task.v)
    sols = []
    cands, statuses = [], []
    solves = converged = its = 0
    for lo, hi in pb.ranges:
        try:
            s = search(request(pb, design, lo, hi), tie_break=False)
        except CagegraspError as exc:
            return StartOutcome((), 0, 0, 0, (f"start {task.index}: {exc}",))
        sol = s.ranked[0][0]
        its += s.iterations
        sols.append(sol)
    poses = tuple((s.q1, s.q2) for s in sols)
    value, _, fq = evaluate(pb, task.v, pb.ranges, poses)
    if math.isfinite(value):
        cands.append(Candidate(value, tuple(task.v), pb.ranges, poses, task.index, "sample",
                               value, its))
    modes = tuple(s.mode for s in sols)
    lo_v, hi_v = pb.bounds.lo, pb.bounds.hi
    r_lo, r_hi = _cover_bounds(pb)
    y0 = pack_start(task.v, value if math.isfinite(value) else min(s.m for s in sols),
                    pb.ranges, [s.x for s in sols])
    for _ in range(ROUNDS):
        js = solve_joint(pb.base, modes, y0, lo_v, hi_v, r_lo, r_hi, pb.cover is not None,
                         pb.max_strain)
        solves += 1
        its += js.iterations
        statuses.append(js.status)
        if not js.converged:
            break
        converged += 1
        value, _, fq = evaluate(pb, js.v, js.ranges, js.poses)
        if math.isfinite(value) and abs(value - js.t) <= AGREE:
            cands.append(Candidate(value, js.v, js.ranges, js.poses, task.index, "joint", js.t, its))
            break
        if not math.isfinite(value):
            break
        new = tuple(mode_of(fq, j, pb.condition) for j in range(pb.k))
        if new == modes:
            break
        modes, y0 = new, np.array(js.x)
    return StartOutcome(tuple(cands), solves, converged, its, tuple(statuses))


def _cover_bounds(pb: CodesignProblem):
    """Per range the bounds of ``R_min`` and of ``R_max`` (mm): ``(lo, hi)`` pairs."""
    if pb.cover is None:
        return [(lo, lo) for lo, _ in pb.ranges], [(hi, hi) for _, hi in pb.ranges]
    a, b = pb.cover
    k = pb.k
    r_min = [(a, a) if i == 0 else (a, b) for i in range(k)]
    r_max = [(b, b) if i == k - 1 else (a, b) for i in range(k)]
    return r_min, r_max


# ----------------------------------------------------------------- the answer
@dataclass(frozen=True)
class RangeResult:
    """One object range at the co-designed hand (mm, deg)."""

    r_min: float
    r_max: float
    q1: float
    q2: float
    margins: Mapping[str, float]
    margin: float
    limiting: str
    exact: dict | None       # the exact check's JSON at the pose, with its verdict for the range

    def __post_init__(self):
        object.__setattr__(self, "margins", MappingProxyType(dict(self.margins)))

    @property
    def certified(self) -> bool:
        return self.exact is not None and self.exact.get("verdict") == "holds"

    def to_json(self) -> dict:
        return {"r_min": self.r_min, "r_max": self.r_max, "q1": self.q1, "q2": self.q2,
                "margins": dict(self.margins), "margin": self.margin, "limiting": self.limiting,
                "certified": self.certified, "exact": self.exact}


@dataclass(frozen=True)
class CodesignResult:
    """The co-designed hand (frozen).

    Attributes:
        design: the hand, its foam the shared foam (``foam_bounds`` = ``[foam, foam]``).
        ranges: per object range its pose, reference margins and exact check.
        margin: the worst margin over the ranges (mm), reference path.
        nlp_margin: the winning candidate's value (mm), before the polish.
        feasible: ``margin > 0``; certified: every range's exact verdict ``holds``.
        varied: the keys varied; at_bounds: the varied keys at a bound, ``key -> "min"|"max"``.
        advice: what limits an infeasible (or uncertified) answer.
        status: ``"optimal"`` (a converged joint IPOPT solve won) or ``"sampled"``
            (a sampled design's per-range optima won).
        starts, solves, converged, iterations, seconds: the search's record.
    """

    design: HandDesign
    ranges: tuple
    margin: float
    nlp_margin: float
    feasible: bool
    certified: bool
    limiting: str
    varied: tuple
    at_bounds: Mapping[str, str]
    advice: str | None
    status: str
    condition: str
    starts: int
    solves: int
    converged: int
    iterations: int
    seconds: float
    cover: tuple | None = None
    executor: str = "in process"
    notes: tuple = field(default=(), compare=False)

    def __post_init__(self):
        object.__setattr__(self, "at_bounds", MappingProxyType(dict(self.at_bounds)))

    def to_json(self) -> dict:
        d = self.design
        return {"design": d.to_dict(), "foam": d.foam, "margin": self.margin,
                "nlp_margin": self.nlp_margin, "feasible": self.feasible,
                "certified": self.certified, "limiting": self.limiting,
                "cover": None if self.cover is None else list(self.cover),
                "ranges": [r.to_json() for r in self.ranges],
                "varied": list(self.varied), "at_bounds": dict(self.at_bounds),
                "advice": self.advice, "status": self.status, "condition": self.condition,
                "starts": self.starts, "solves": self.solves, "converged": self.converged,
                "iterations": self.iterations, "seconds": self.seconds,
                "executor": self.executor}


def _check(pb: CodesignProblem, design: HandDesign, q1: float, q2: float, lo: float, hi: float):
    return check_pose(design, q1, q2, r_min=lo, r_max=hi, foam=design.foam,
                      max_strain=pb.max_strain, condition=pb.condition)


def _polish(pb: CodesignProblem, cand: Candidate, design: HandDesign):
    """Per range ``(q1, q2, reference check)``: ``optimize``'s pose at the candidate's design
    (foam fixed, no certification), or the candidate's pose where that is not better."""
    out = []
    for (lo, hi), (q1, q2) in zip(cand.ranges, cand.poses):
        ref = _check(pb, design, q1, q2, lo, hi)
        best = (q1, q2, ref)
        try:
            r = optimize(design, r_min=lo, r_max=hi, foam=design.foam, max_strain=pb.max_strain,
                         condition=pb.condition, certify=False)
            ref2 = _check(pb, design, r.q1, r.q2, lo, hi)
            if ref2.applicable and ref2.margin > (ref.margin if ref.applicable else -math.inf):
                best = (r.q1, r.q2, ref2)
        except CagegraspError:
            pass
        out.append(best)
    return out


def _certify(pb: CodesignProblem, design: HandDesign, lo: float, hi: float, q1: float, q2: float, ref):
    """``(q1, q2, reference check, exact JSON)`` of one range: the exact check at the pose;
    where it does not hold, ``optimize``'s certification loop at this design (witness cuts
    for the sound condition, a tighter tolerance where undecided), whose pose is taken if
    its verdict is ``holds``."""
    from cagegrasp.kinematics.exact import exact_grasp_range

    try:
        ex = exact_grasp_range(design, q1, q2, design.foam, pb.max_strain,
                               tolerance=pb.tolerance).to_json(lo, hi)
        ex["tolerance"] = pb.tolerance
    except CagegraspError as exc:
        ex = {"verdict": "error", "error": str(exc), "grasp_range": None}
    if ex["verdict"] == "holds":
        return q1, q2, ref, ex
    try:
        r = optimize(design, r_min=lo, r_max=hi, foam=design.foam, max_strain=pb.max_strain,
                     condition=pb.condition, certify=True, tolerance=pb.tolerance)
    except CagegraspError:
        return q1, q2, ref, ex
    if r.certified and r.certified.get("verdict") == "holds":
        return r.q1, r.q2, _check(pb, design, r.q1, r.q2, lo, hi), dict(r.certified)
    return q1, q2, ref, ex


def _at_bounds(pb: CodesignProblem, v) -> dict:
    out = {}
    for key, x, lo, hi in zip(VECTOR_KEYS, v, pb.bounds.lo, pb.bounds.hi):
        if lo < hi:
            tol = AT_BOUND_REL * max(1.0, hi - lo)
            if x <= lo + tol:
                out[key] = "min"
            elif x >= hi - tol:
                out[key] = "max"
    return out


def _advice(pb: CodesignProblem, ranges: list, design: HandDesign, at_bounds: dict) -> str:
    """What limits an infeasible answer: the worst range's limiting condition, how its range
    would have to change, and the varied keys at their bounds."""
    from cagegrasp.optimize.advice import FIXES, base_side_gap, range_change

    worst = min(ranges, key=lambda r: r.margin)
    m = slots(worst.margins, pb.condition)
    change = range_change(worst.r_min, worst.r_max,
                          -min(m["tip"], m["side"], m["soft"]), -m["fit"])
    fix = FIXES[worst.limiting]
    parts = [f"infeasible: the worst margin is {worst.margin:.2f} mm, on the range "
             f"{worst.r_min:g}-{worst.r_max:g} mm, limited by {worst.limiting} ({fix})"]
    if change:
        parts.append(f"that range becomes feasible at this hand with {' and '.join(change)}")
    l_base = base_side_gap(design)
    if worst.r_min <= l_base / 2.0:
        parts.append(f"R_min must exceed {l_base / 2.0:.2f} mm at any pose of this hand "
                     "(the side gap between the base links)")
    if pb.cover is not None:
        parts.append(f"the cover [{pb.cover[0]:g}, {pb.cover[1]:g}] mm needs more poses "
                     f"than {pb.k}, or wider bounds")
    if at_bounds:
        parts.append("at the bounds: " + ", ".join(f"{k} at its {s} {_bound(pb, k, s):g} mm"
                                                   for k, s in at_bounds.items()))
    elif pb.bounds.varied:
        parts.append("no varied key is at a bound")
    else:
        parts.append("nothing is varied: give a bounds file")
    return "; ".join(parts) + "."


def _bound(pb: CodesignProblem, key: str, side: str) -> float:
    j = VECTOR_KEYS.index(key)
    return pb.bounds.lo[j] if side == "min" else pb.bounds.hi[j]


def codesign_problem(pb: CodesignProblem, *, jobs: int | None = None, scheduler: str | None = None,
                     exact: bool = True, progress: Callable[[int], object] | None = None,
                     scheduler_timeout: float | None = None) -> CodesignResult:
    """Solve a validated problem (module docstring) on the executor of ``jobs`` / ``scheduler``.

    Raises:
        NotConvergedError: no start gave a candidate the reference confirms.
        ExecutorError: a task failed on the cluster.
    """
    from cagegrasp.optimize.executor import executor

    t0 = time.perf_counter()
    tasks = [StartTask(pb, i, v) for i, v in enumerate(start_vectors(pb))]
    outcomes = []
    exact = boolean("exact", exact)
    with executor(jobs, scheduler, scheduler_timeout, preload=(run_start.__module__,)) as ex:
        where = ex.spec.describe()
        for i, out in ex.run(run_start, tasks, label=lambda i: f"start {i}"):
            outcomes.append(out)
            if progress is not None:
                progress(i)
    cands = sorted((c for o in outcomes for c in o.candidates),
                   key=lambda c: (-c.value, c.start, c.source != "joint"))
    solves = sum(o.solves for o in outcomes)
    conv = sum(o.converged for o in outcomes)
    its = sum(o.iterations for o in outcomes)
    for cand in cands[:POLISH_CANDIDATES]:
        design = design_at(pb.base, cand.v, name=f"{pb.base.name}_codesign")
        design = design.replace(foam_bounds=(design.foam, design.foam))
        pol = _polish(pb, cand, design)
        refs = [r for _, _, r in pol]
        if not all(r.applicable for r in refs):
            continue
        worst = min(r.margin for r in refs)
        if worst < cand.value - AGREE:
            continue
        ranges = []
        for (lo, hi), (q1, q2, ref) in zip(cand.ranges, pol):
            ex_json = None
            if exact:
                q1, q2, ref, ex_json = _certify(pb, design, lo, hi, q1, q2, ref)
            ranges.append(RangeResult(lo, hi, q1, q2, ref.margins, ref.margin, ref.limiting, ex_json))
        margin, limiting, _ = summarise({i: r.margin for i, r in enumerate(ranges)},
                                        tuple(range(len(ranges))))
        limiting = ranges[limiting].limiting
        at_b = _at_bounds(pb, cand.v)
        feasible = margin > 0.0
        certified = exact and all(r.certified for r in ranges)
        text = None if feasible else _advice(pb, ranges, design, at_b)
        if feasible and exact and not certified:
            bad = [f"{r.r_min:g}-{r.r_max:g} mm ({r.exact.get('verdict')})" for r in ranges
                   if not r.certified]
            text = ("the sufficient condition holds but the exact check does not certify "
                    + ", ".join(bad))
        return CodesignResult(design, tuple(ranges), margin, cand.value, feasible, certified,
                              limiting, pb.bounds.varied, at_b, text,
                              "optimal" if cand.source == "joint" else "sampled", pb.condition,
                              len(tasks), solves, conv, its, time.perf_counter() - t0, pb.cover,
                              where)
    last = next((s for o in outcomes for s in o.statuses), "no start")
    raise NotConvergedError(f"none of the {min(len(cands), POLISH_CANDIDATES)} best candidates is one "
                            f"the reference path confirms ({last})", its)


def codesign(base: HandDesign, bounds: DesignBounds, *,
             objects: Sequence[tuple[float, float]] | str | None = None,
             cover: tuple[float, float] | None = None, poses: int | None = None,
             max_strain: float | None = None, condition: str | None = None, starts: int = 32, seed: int = 0,
             tolerance: float = EXACT_TOLERANCE, jobs: int | None = None, scheduler: str | None = None,
             exact: bool = True, scheduler_timeout: float | None = None) -> CodesignResult:
    """The hand's dimensions and one foam that maximise the worst margin over object ranges.

    Args:
        base: gives every key that is not varied.
        bounds: the varied keys' bounds (:func:`cagegrasp.design.bounds.load_bounds`).
        objects: radius ranges (``"20-25,30"`` or pairs, mm); or ``cover=(R_lo, R_hi)``
            with ``poses`` contiguous ranges whose break points are variables.
        condition: ``"sound"`` or ``"paper"``, as ``optimize``.
        starts: the multistart's size; ``jobs`` / ``scheduler``: where the starts run
            (:mod:`~cagegrasp.optimize.executor`).
        exact: certify every pose by the exact check (``tolerance`` mm).

    Returns:
        A :class:`CodesignResult`: the margins are the reference path's at the
        returned design and poses.
    """
    pb = make_problem(base, bounds, objects=objects, cover=cover, poses=poses,
                      max_strain=max_strain, condition=condition, starts=starts, seed=seed,
                      tolerance=tolerance)
    return codesign_problem(pb, jobs=jobs, scheduler=scheduler, exact=exact,
                            scheduler_timeout=scheduler_timeout)

