"""Solving one sweep case: the optimiser, guarded by a coarse grid shared by every case.

The quantities depend on the pose, the foam and max_strain, not on the object
range, and the margins are affine in ``R_min`` and ``R_max`` (docs/geometry.md
section 4). So one grid of poses and foam thicknesses per max_strain serves
every case of a sweep: a case's best valid grid point within its foam bounds
costs microseconds. It is the answer where the optimiser does not converge,
and the floor its answer must reach (else the grid point is kept, and the
status says so).

The row's margins are always recomputed by
:func:`cagegrasp.kinematics.quantities.check_pose` at the reported pose, so a
row never states a margin its pose does not have. Lengths in mm, angles in deg.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterable

import numpy as np
from numpy.typing import ArrayLike

from cagegrasp.design.conditions import ALL_MARGINS, CONDITIONS, DEFAULT_CONDITION, margins
from cagegrasp.design.hand import HandDesign
from cagegrasp.exceptions import CagegraspError, SolverError
from cagegrasp.kinematics.exact import exact_grasp_range
from cagegrasp.kinematics.quantities import BatchQuantities, batch_quantities, check_pose
from cagegrasp.optimize.optimizer import optimize
from cagegrasp.studies.sweep_case import Case, case_class, fmt
from cagegrasp.tolerances import BOUND_EPS, EXACT_TOLERANCE, LENGTH_EPS

if TYPE_CHECKING:
    from cagegrasp.design.objects.inscribed import Inscribed
    from cagegrasp.design.objects.model import ObjectModel
    from cagegrasp.kinematics.placement import NoPlacement, Placement

Q_STEP_DEG = 5.0  #: grid step of q1 and q2 (deg)


@dataclass(frozen=True)
class Grid:
    """The quantities on a grid of (q1, q2, foam) for one max_strain (flat arrays)."""

    q1: np.ndarray
    q2: np.ndarray
    foam: np.ndarray
    b: BatchQuantities
    valid: np.ndarray


def build_grid(design: HandDesign, foam_values: ArrayLike, max_strain: float) -> Grid:
    """Evaluate the quantities on the design's joint limits times ``foam_values`` (mm)."""
    axes = [np.unique(np.append(np.arange(lo, hi, Q_STEP_DEG), hi))
            for lo, hi in (design.q1_limits, design.q2_limits)]
    Q1, Q2, F = (a.ravel() for a in np.meshgrid(*axes, np.asarray(foam_values, float)))
    b = batch_quantities(design, Q1, Q2, F, max_strain)
    return Grid(Q1, Q2, F, b, b.collision_free & b.applicable)


@dataclass(frozen=True)
class CaseResult:
    """The solved case: the pose (deg), the foam (mm), the margins (mm) and the solver's status."""

    q1: float
    q2: float
    foam: float
    margins: dict
    margin: float
    limiting: str
    feasible: bool
    status: str
    exact: object = None   #: the class's exact check (the sound condition's certificate)


class CaseSolver:
    """Solves sweep cases of one design; grids are built once per max_strain and reused."""

    def __init__(self, design: HandDesign, foam_values, *, exact: bool = False,
                 tolerance: float = EXACT_TOLERANCE, condition: str = DEFAULT_CONDITION, objects=()):
        self.design = design
        self.objects = tuple(objects)   # sweep --object: the ObjectModels, one per radius
        self._prepared: dict | None = None  # fmt(radius used) -> (ObjectModel, Inscribed)
        self.condition = condition
        self.foam_values = np.asarray(foam_values, dtype=float)
        self.exact = exact
        self.tolerance = tolerance
        self._grids: dict[float, Grid] = {}
        self._poses: dict[tuple, tuple | None] = {}  # class -> (q1, q2, foam, status, exact)

    def prepare(self, max_strains: Iterable[float]) -> None:
        """Build the grids of these max_strain values (once per process: each worker builds its own)."""
        for ms in max_strains:
            if ms not in self._grids:
                self._grids[ms] = build_grid(self.design, self.foam_values, ms)

    def grid(self, case: Case) -> Grid:
        """The grid of the case's max_strain (built on first use)."""
        self.prepare([case.max_strain])
        return self._grids[case.max_strain]

    def grid_best(self, case: Case) -> tuple[float, float, float, float] | None:
        """``(q1, q2, foam, margin)`` of the best valid grid point within the case's foam bounds (or None)."""
        g = self.grid(case)
        ok = g.valid & (g.foam >= case.foam_min - BOUND_EPS) & (g.foam <= case.foam_max + BOUND_EPS)
        if not ok.any():
            return None
        b = g.b
        m = margins(case.r_min, case.r_max, b.d_tip, b.L, b.D, b.a, b.R_fit, b.S_axis)
        design_margin = np.where(ok, np.min([m[k] for k in CONDITIONS[self.condition]], axis=0),
                                 -np.inf)
        k = int(np.argmax(design_margin))
        return float(g.q1[k]), float(g.q2[k]), float(g.foam[k]), float(design_margin[k])

    def solve(self, case: Case) -> CaseResult:
        """The case's best pose and foam: the optimiser's, else the best grid point.

        The pose is solved for the case's *class* (:func:`case_class`): every
        margin is ``R_min`` minus a function of the pose and foam (tip, side, soft)
        or that function minus ``R_max`` (fit), so ``margin = R_min + min(-t, -s,
        -o, F - c)`` with ``c = R_min + R_max``, and the optimal set, the tie-break
        order included, depends on ``c``, the foam bounds and max_strain only. The
        class is solved once per process at the canonical radii ``R_min = R_max =
        c / 2``; each row's margins are then computed at its own radii. A row
        depends on its own inputs only, so resumed and parallel sweeps write the
        same rows.
        """
        key = case_class(case)
        if key not in self._poses:
            c = key[3]
            canon = dataclasses.replace(case, r_min=c / 2, r_max=c / 2)
            start = self.grid_best(canon)
            if start is None:
                self._poses[key] = None
            else:
                self._poses[key] = refine(self.design, canon, start, self.condition, self.tolerance)
        pose = self._poses[key]
        if pose is None:
            return CaseResult(None, None, None, dict.fromkeys(ALL_MARGINS), None, "", False,
                              "no valid pose")
        q1, q2, foam, status, exact = pose
        res = check_pose(self.design, q1, q2, r_min=case.r_min, r_max=case.r_max, foam=foam,
                         max_strain=case.max_strain, condition=self.condition)
        # the sound condition's rows are certified: feasible needs the exact verdict 'holds'
        # for the row's own radii (the class's exact check at its pose)
        certified = exact is None or exact.verdict(case.r_min, case.r_max) == "holds"
        if self.condition == "sound" and exact is None:
            certified = False
        return CaseResult(q1, q2, foam, res.margins, res.margin, res.limiting,
                          res.holds and certified, status, exact)

    def row(self, case: Case) -> list[str]:
        """The case's CSV row (:func:`cagegrasp.studies.sweep.columns` order)."""
        r = self.solve(case)
        if self.objects:
            obj, ins = self.object_of(case)
            r, pl = self.place(case, r, obj, ins)
        cells = list(case.key()) + [fmt(r.q1), fmt(r.q2), fmt(r.foam), fmt(r.margin)]
        cells += [fmt(r.margins[k]) for k in ALL_MARGINS]
        cells += [r.limiting, fmt(r.feasible), r.status]
        if self.exact:
            cells += self._exact_cells(case, r)
        if self.objects:
            from cagegrasp.kinematics.placement import Placement

            placed = isinstance(pl, Placement)
            cells += [obj.name, fmt(float(ins.best.radius)), fmt(float(ins.best.bound)),
                      fmt(float(pl.clearance)) if placed else "",
                      "" if placed or pl is None else pl.limiting]
        return cells

    def object_of(self, case: Case) -> tuple[ObjectModel, Inscribed]:
        """The prepared object whose certain inscribed radius is the case's (``sweep --object``)."""
        from cagegrasp.optimize.objects import prepare_object

        if self._prepared is None:
            pairs = [prepare_object(o) for o in self.objects]
            self._prepared = {fmt(float(i.best.certain)): (o, i) for o, i in pairs}
        return self._prepared[fmt(case.r_min)]

    def place(self, case: Case, r: CaseResult, obj: ObjectModel, ins: Inscribed
              ) -> tuple[CaseResult, Placement | NoPlacement | None]:
        """``(row result, placement)``: the object's placement at the sphere's answer; a row is
        feasible only with one. Where the sphere's feasible answer has none, the row becomes
        ``optimize(design, object=obj)``'s answer over the case's foam bounds (it tries the
        grid poses, best sphere margin first, and certifies the one it returns), its margins
        recomputed at its pose; ``placement`` None: no pose to place at."""
        from cagegrasp.kinematics.placement import Placement
        from cagegrasp.optimize.objects import placement_at

        if r.q1 is None:
            return r, None
        pl = placement_at(self.design, obj, ins, r.q1, r.q2, r.foam, case.max_strain)
        if isinstance(pl, Placement) or not r.feasible:
            return dataclasses.replace(r, feasible=bool(r.feasible and isinstance(pl, Placement))), pl
        foam = dict(foam=case.foam_min) if case.foam_min == case.foam_max else \
            dict(foam_bounds=(case.foam_min, case.foam_max))
        try:
            res = optimize(self.design, object=obj, max_strain=case.max_strain,
                           condition=self.condition, tolerance=self.tolerance, **foam)
        except SolverError:
            return dataclasses.replace(r, feasible=False), pl
        if not res.feasible:
            return dataclasses.replace(r, feasible=False), pl
        chk = check_pose(self.design, res.q1, res.q2, r_min=case.r_min, r_max=case.r_max,
                         foam=res.foam, max_strain=case.max_strain, condition=self.condition)
        return CaseResult(res.q1, res.q2, res.foam, chk.margins, chk.margin, chk.limiting,
                          bool(chk.holds), res.status, None), res.placement

    def _exact_cells(self, case: Case, r: CaseResult) -> list[str]:
        if r.q1 is None:
            return [""] * 7
        try:
            full = r.exact if r.exact is not None else exact_grasp_range(
                self.design, r.q1, r.q2, r.foam, case.max_strain, tolerance=self.tolerance)
            ex = full.to_json(case.r_min, case.r_max)
        except CagegraspError as exc:
            return [""] * 6 + [f"error: {exc}"]
        gr = ex["grasp_range"] or (None, None)
        rr = ex["rigid_range"] or (None, None)   # None: no cage pocket at this pose
        return [fmt(rr[0]), fmt(rr[1]), fmt(ex["soft_sup"]),
                fmt(gr[0]), fmt(gr[1]), fmt(ex["bound"]), str(ex["verdict"])]


def refine(design: HandDesign, case: Case, start: tuple[float, float, float, float], condition: str = DEFAULT_CONDITION,
           tolerance: float = EXACT_TOLERANCE) -> tuple:
    """The optimiser's ``(q1, q2, foam, status, exact)`` for the case.

    ``exact``: the exact check at the answer (the sound condition's certification, at
    ``tolerance``), or None (the paper condition, or the grid point).

    ``optimize`` over the case's foam bounds (a fixed foam when they are equal:
    grasp pose selection). It is called without history (not ``select_pose``,
    whose warm start depends on the previous call), so a row depends on its
    case only and a resumed or parallel sweep writes the same rows.
    ``design``'s foam bounds must contain the case's. A solve that does not
    converge leaves the grid point, with the solver's status; so does an
    answer below the best grid point.
    """
    foam = dict(foam=case.foam_min) if case.foam_min == case.foam_max else \
        dict(foam_bounds=(case.foam_min, case.foam_max))
    try:
        r = optimize(design, r_min=case.r_min, r_max=case.r_max, max_strain=case.max_strain,
                     condition=condition, tolerance=tolerance, **foam)
    except SolverError as exc:
        return start[0], start[1], start[2], f"grid ({exc.status or 'solver failure'})", None
    if r.margin < start[3] - LENGTH_EPS and not r.cuts:
        return start[0], start[1], start[2], f"grid (above the optimiser's {r.status})", None
    return r.q1, r.q2, r.foam, r.status, r.exact
