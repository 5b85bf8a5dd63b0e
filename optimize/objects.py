"""Optimising and selecting a grasp for objects of any shape (docs/objects.md section 4).

The conditions of docs/geometry.md hold for an object when they hold for a
sphere inscribed in it (the paper's Section V): the sphere moves with the object,
so if it is caged the object is, and wherever the object can be its sphere can be,
so if the sphere presses into the soft parts the object does. Each object's
sphere enters with the radius that certainly fits, ``radius - bound``
(:mod:`cagegrasp.design.objects.inscribed`); several objects give the range of
those radii. What the sphere does not cover is the **placement**
(:mod:`cagegrasp.kinematics.placement`): every object must clear the rigid parts
at the grasp pose and along the closing path.

:func:`optimize_objects` (``optimize(design, object=...)``):

1. the sphere's optimum for the radii (``optimize``, certified by the exact check
   by default);
2. a placement of every object at that pose;
3. if one is missing, the poses of a grid over the joint limits (:data:`GRID_STEP`
   deg) whose sphere margins are positive, best margin first, are tried with the
   placement search (at most :data:`MAX_FALLBACK` poses); the first pose where
   every object has a placement is the answer, its margins those of the reference
   path (``check_pose``) and, with certification, its exact check re-run there.
   Such an answer is the best *grid* pose with a placement (status
   ``"placement"``), not an optimum of the continuous problem;
4. if no pose has a placement, the answer is infeasible and ``limiting`` names
   the blocking part of the best attempt (``"the box's corner hits finger 2's
   distal link at pose ..."``).

:func:`select_objects` (``select_pose(design, object=...)``) is the same on
``select_pose`` (no exact check, docs/geometry.md section 5.1); it prepares the
object once (:func:`prepare_object`: the inscribed sphere and the coal geometry,
cached) so that a call costs the table look-up and the placement search.
"""

from __future__ import annotations

import functools
import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from cagegrasp.design.objects import Inscribed, ObjectModel, inscribed_sphere, load_object
from cagegrasp.kinematics.placement import NoPlacement, Placement, object_geometry, search_placement
from cagegrasp.tolerances import GRID_END_EPS

if TYPE_CHECKING:
    from collections.abc import Callable

    from cagegrasp.design.hand import HandDesign
    from cagegrasp.optimize.result import Result

#: Step (deg) of the pose grid searched when the optimum has no placement.
GRID_STEP = 2.5
#: The most grid poses tried by the placement search after the optimum.
MAX_FALLBACK = 24

#: an object as the optimisers take it: a model, a spec or file, or several of them
ObjectSpec = ObjectModel | str | Sequence[ObjectModel | str]


@dataclass(frozen=True)
class ObjectResult:
    """A grasp of objects of any shape: the sphere's answer, the objects and their placements.

    Attributes:
        result: the sphere's :class:`~cagegrasp.optimize.result.Result` at the returned pose
            (its margins, exact check and advice are those of the radii ``r_min..r_max``).
        objects, inscribed: the objects and their inscribed spheres.
        placements: one :class:`Placement` or :class:`NoPlacement` per object.
        feasible: the sphere's answer is feasible (certified when certification ran) and
            every object has a placement.
        status: the sphere's status, or ``"placement"`` for a grid pose found after the
            optimum had no placement.
        limiting: what limits an infeasible answer (a margin, or the part that blocks).
    """

    result: object
    objects: tuple
    inscribed: tuple
    placements: tuple
    feasible: bool
    status: str
    limiting: str
    tried_poses: int = 0
    solve_time_s: float = 0.0
    advice: str | None = None

    @property
    def q1(self) -> float:
        return self.result.q1

    @property
    def q2(self) -> float:
        return self.result.q2

    @property
    def foam(self) -> float:
        return self.result.foam

    @property
    def placement(self) -> Placement | NoPlacement:
        return self.placements[0]

    def to_json(self) -> dict:
        """The optimiser's JSON with ``object`` and ``placement`` (one object) or ``objects``."""
        out = self.result.to_json()
        out.update(feasible=self.feasible, status=self.status, limiting=self.limiting,
                   solve_time_s=self.solve_time_s)
        if self.advice is not None and not self.feasible:
            out["advice"] = self.advice
        entries = [object_entry(o, i, p) for o, i, p in zip(self.objects, self.inscribed,
                                                              self.placements)]
        if len(entries) == 1:
            out.update(entries[0])
        else:
            out["objects"] = entries
        out["sphere_feasible"] = bool(self.result.feasible)
        out["tried_poses"] = self.tried_poses
        return out


def object_json(obj: ObjectModel, ins: Inscribed) -> dict:
    return {"name": obj.name, "shape": obj.spec, "inscribed": ins.best.to_json()}


def object_entry(obj: ObjectModel, ins: Inscribed, pl: Placement | NoPlacement) -> dict:
    """``{"object", "placement"}`` (``placement`` null and ``limiting`` when there is none)."""
    out = {"object": object_json(obj, ins)}
    if isinstance(pl, Placement):
        out["placement"] = pl.to_json()
        out["placement"]["sphere"] = pl.sphere.to_json()
    else:
        out["placement"] = None
        out["placement_limiting"] = pl.limiting
    return out


@functools.lru_cache(maxsize=64)
def _prepared(obj: ObjectModel) -> Inscribed:
    return inscribed_sphere(obj)


def prepare_object(obj: ObjectModel | str) -> tuple[ObjectModel, Inscribed]:
    """The object (from a spec, a file or itself) and its inscribed sphere, with its coal geometry
    built (cached per object: a second call costs nothing). For robot code,
    :func:`cagegrasp.optimize.select.prepare` with ``object=`` then runs the placement
    searches ``select_pose(design, object=obj)`` needs, once (module docstring)."""
    obj = load_object(obj)
    ins = _prepared(obj) if obj.is_primitive else inscribed_sphere_of(obj)
    object_geometry(obj)
    return obj, ins


_INSCRIBED: dict = {}


def inscribed_sphere_of(obj: ObjectModel) -> Inscribed:
    """The inscribed sphere of a mesh object, cached by identity (a mesh's arrays are not part of
    its equality, so two meshes of one name must not share an answer)."""
    hit = _INSCRIBED.get(id(obj))
    if hit is not None and hit[0] is obj:
        return hit[1]
    ins = inscribed_sphere(obj)
    with _LOCK:
        if len(_INSCRIBED) >= 64:
            _INSCRIBED.pop(next(iter(_INSCRIBED)), None)
        _INSCRIBED[id(obj)] = (obj, ins)
    return ins


def _objects(object) -> list[tuple[ObjectModel, Inscribed]]:
    items = list(object) if isinstance(object, (list, tuple)) else [object]
    if not items:
        from cagegrasp.exceptions import ObjectError
        raise ObjectError("object", object, "give at least one object")
    return [prepare_object(o) for o in items]


def _radii(prepared) -> tuple[float, float]:
    from cagegrasp.exceptions import ObjectError
    rs = [ins.best.certain for _, ins in prepared]
    for (obj, ins), r in zip(prepared, rs):
        if not r > 0:
            raise ObjectError("object", obj.name, f"its inscribed sphere has no certain radius "
                              f"({ins.best.radius:.3g} +- {ins.best.bound:.3g} mm)")
    return min(rs), max(rs)


#: Placements found, by (object identity, design, pose, foam, max_strain): the search is a
#: deterministic function of them, so robot code asking again for a prepared object gets
#: the same answer without searching (the last :data:`PLACEMENT_CACHE` of them).
PLACEMENT_CACHE = 256
_PLACEMENTS: dict = {}


def clear_placements() -> None:
    """Forget the cached placements and grid poses (benchmarks measure the search itself)."""
    with _LOCK:
        _PLACEMENTS.clear()
    _grid_poses.cache_clear()
    _check_at.cache_clear()


_LOCK = threading.Lock()   # the caches are shared by every thread (the searches run outside it)


def _place(design, obj, ins, q1, q2, foam, max_strain):
    """The placement at the pose: the search's answer, found before or searched now.

    A placement found before was found by the search at this very pose (the key), its fit
    and closing path checked there; its fit is re-checked (:func:`recheck` without the path,
    a fraction of a millisecond), so a cached transform that no longer clears is never
    returned: a failed re-check (which a deterministic search cannot produce) searches again."""
    key = (id(obj), design, float(q1), float(q2), float(foam), float(max_strain))
    with _LOCK:
        hit = _PLACEMENTS.get(key)
    if hit is not None and hit[0] is obj:
        pl = hit[1]
        if not isinstance(pl, Placement):
            return pl
        checked = recheck(design, obj, pl, foam, max_strain, path=False)
        if checked is not None:
            return checked
    pl = search_placement(design, obj, ins, q1, q2, foam, max_strain)
    with _LOCK:
        if len(_PLACEMENTS) >= PLACEMENT_CACHE:
            _PLACEMENTS.pop(next(iter(_PLACEMENTS)), None)
        _PLACEMENTS[key] = (obj, pl)
    return pl


def recheck(design: HandDesign, obj: ObjectModel, pl: Placement, foam: float, max_strain: float,
            path: bool = True) -> Placement | None:
    """``pl`` with its fit (and, with ``path``, its closing) clearance computed again at its
    pose and transform (:func:`~cagegrasp.kinematics.placement.fit`,
    :func:`~cagegrasp.kinematics.placement.closing_clearance`), or None when one is not
    positive."""
    import dataclasses

    from cagegrasp.kinematics.placement import closing_clearance, fit
    q1, q2 = pl.pose
    f = fit(design, obj, pl.T_hand_object, q1, q2, foam, max_strain)
    if not f.clearance > 0:
        return None
    if not path:
        return dataclasses.replace(pl, fit_clearance=f.clearance)
    c = closing_clearance(design, obj, pl.T_hand_object, q1, q2, foam, max_strain)
    if not c.clearance > 0:
        return None
    return dataclasses.replace(pl, fit_clearance=f.clearance, closing_clearance=c.clearance)


def placement_at(design: HandDesign, obj: ObjectModel, ins: Inscribed, q1: float, q2: float, foam: float,
                 max_strain: float) -> Placement | NoPlacement:
    """The object's placement at the pose (:func:`cagegrasp.kinematics.placement.search_placement`,
    cached as :func:`select_pose` caches it): a Placement, or a NoPlacement naming the blocker."""
    return _place(design, obj, ins, q1, q2, foam, max_strain)


def _place_all(design, prepared, q1, q2, foam, max_strain):
    out = []
    for obj, ins in prepared:
        out.append(_place(design, obj, ins, q1, q2, foam, max_strain))
        if not isinstance(out[-1], Placement):
            break
    return out


def _limiting_text(pls) -> str:
    for p in pls:
        if isinstance(p, NoPlacement):
            return p.limiting
    return ""


@functools.lru_cache(maxsize=64)
def _grid_poses(design, foam, max_strain, r_min, r_max, condition):
    """The grid poses with positive sphere margins, best first: ``((margin, q1, q2), ...)``
    (cached: a function of its arguments)."""
    from cagegrasp.kinematics.quantities import batch_quantities
    q1s = np.arange(design.q1_limits[0], design.q1_limits[1] + GRID_END_EPS, GRID_STEP)
    q2s = np.arange(design.q2_limits[0], design.q2_limits[1] + GRID_END_EPS, GRID_STEP)
    Q1, Q2 = np.meshgrid(q1s, q2s, indexing="ij")
    bq = batch_quantities(design, Q1.ravel(), Q2.ravel(), foam, max_strain)
    soft = (r_min - bq.S_axis if condition == "sound"
            else r_min - (bq.D / math.sqrt(3.0) - bq.a))
    m = np.minimum.reduce([r_min - bq.d_tip / math.sqrt(3.0), r_min - bq.L / 2.0, soft,
                           bq.R_fit - r_max])
    ok = bq.collision_free & bq.applicable & (m > 0)
    idx = np.flatnonzero(ok)
    idx = idx[np.argsort(-m[idx], kind="stable")]
    return tuple((float(m[k]), float(Q1.ravel()[k]), float(Q2.ravel()[k])) for k in idx)


@functools.lru_cache(maxsize=256)
def _check_at(design, q1, q2, foam, max_strain, r_min, r_max, condition):
    """``check_pose`` at a grid pose (cached: a function of its arguments; the result is frozen)."""
    from cagegrasp.kinematics.quantities import check_pose
    return check_pose(design, q1, q2, r_min=r_min, r_max=r_max, foam=foam, max_strain=max_strain,
                      condition=condition)


def _fixed_pose_result(design, q1, q2, foam, max_strain, r_min, r_max, condition, certify,
                       tolerance, budget, dt):
    """The sphere's answer at a fixed pose: the reference margins, and the exact check."""
    from cagegrasp.design.conditions import CONDITIONS
    from cagegrasp.optimize.result import Result, summarise
    res = _check_at(design, float(q1), float(q2), float(foam), float(max_strain), float(r_min),
                    float(r_max), condition)
    m = dict(res.margins)
    margin, limiting, active = summarise(m, CONDITIONS[condition])
    feasible = margin > 0.0
    certified, advice = None, None
    if certify:
        from cagegrasp.kinematics.exact import exact_grasp_range
        ex = exact_grasp_range(design, q1, q2, foam, max_strain, tolerance=tolerance, **budget)
        certified = ex.to_json(r_min, r_max)
        certified["tolerance"] = tolerance
        if certified["verdict"] != "holds":
            feasible = False
            advice = (f"the exact check at this pose says {certified['verdict']} for "
                      f"[{r_min:g}, {r_max:g}] mm")
    return Result(q1, q2, None, foam, m, margin, active, feasible, limiting, "placement", 0, dt,
                  r_min, r_max, advice, certified=certified, condition=condition)


def _answer(base, prepared, pls, tried, t0, status=None):
    ok = _all_placed(pls, prepared)
    pls = list(pls) + [NoPlacement("not searched: an earlier object has no placement", -math.inf,
                                   "")] * (len(prepared) - len(pls))
    feasible = bool(base.feasible and ok)
    limiting = base.limiting if not base.feasible or ok else _limiting_text(pls)
    advice = base.advice if not base.feasible else (None if ok else
                                                     "no pose tried has a placement: " + limiting)
    return ObjectResult(base, tuple(o for o, _ in prepared), tuple(i for _, i in prepared),
                        tuple(pls), feasible, status or base.status, limiting, tried,
                        time.perf_counter() - t0, advice)


def optimize_objects(design: HandDesign | str, object: ObjectSpec, foam: float | None = None,
                     foam_bounds: tuple[float, float] | None = None, max_strain: float | None = None, *,
                     condition: str | None = None, certify: bool | None = None,
                     tolerance: float | None = None, max_memory: float | None = None,
                     max_seconds: float | None = None, solve: Callable[..., Result] | None = None,
                     **kw: Any) -> ObjectResult:
    """``optimize`` for objects of any shape (module docstring).

    ``solve``: the sphere's optimiser (``optimize`` with the radii; passed in by
    ``optimize(design, object=...)``, so that this module does not import it).
    """
    from cagegrasp.tolerances import EXACT_TOLERANCE
    optimize = solve
    t0, design, prepared, r_min, r_max, condition = _start(design, object, condition)
    tolerance = EXACT_TOLERANCE if tolerance is None else tolerance
    base = optimize(design, r_min=r_min, r_max=r_max, foam=foam, foam_bounds=foam_bounds,
                    max_strain=max_strain, condition=condition, certify=certify,
                    tolerance=tolerance, max_memory=max_memory, max_seconds=max_seconds, **kw)
    s = design.max_strain if max_strain is None else max_strain
    pls = _place_all(design, prepared, base.q1, base.q2, base.foam, s)
    if _all_placed(pls, prepared) or not base.feasible:
        return _answer(base, prepared, pls, 1, t0)
    if certify is None:
        certify = condition == "sound"
    return _fallback(design, prepared, base, pls, s, condition, certify, tolerance,
                     {"max_memory": max_memory, "max_seconds": max_seconds}, t0)


def _start(design, object, condition):
    """The clock, the design, the prepared objects, their radii's range and the condition."""
    from cagegrasp.design.conditions import DEFAULT_CONDITION
    from cagegrasp.design.validate import as_design
    t0 = time.perf_counter()
    design = as_design(design)
    prepared = _objects(object)
    r_min, r_max = _radii(prepared)
    return t0, design, prepared, r_min, r_max, DEFAULT_CONDITION if condition is None else condition


def _all_placed(pls, prepared) -> bool:
    return len(pls) == len(prepared) and all(isinstance(p, Placement) for p in pls)


def _fallback(design, prepared, base, first, s, condition, certify, tolerance, budget, t0):
    """Step 3 of the module docstring: the grid poses, best sphere margin first."""
    r_min, r_max = base.r_min, base.r_max
    tried = 1
    for _m, q1, q2 in _grid_poses(design, float(base.foam), float(s), float(r_min), float(r_max),
                                 condition)[:MAX_FALLBACK]:
        tried += 1
        cand = _place_all(design, prepared, q1, q2, base.foam, s)
        if _all_placed(cand, prepared):
            res = _fixed_pose_result(design, q1, q2, base.foam, s, r_min, r_max, condition,
                                     certify, tolerance, budget, time.perf_counter() - t0)
            if res.feasible:
                return _answer(res, prepared, cand, tried, t0)
    return _answer(base, prepared, first, tried, t0)


def select_objects(design: HandDesign | str, object: ObjectSpec, foam: float | None = None,
                   max_strain: float | None = None, *, condition: str | None = None,
                   solve: Callable[..., Result] | None = None, **kw: Any) -> ObjectResult:
    """``select_pose`` for objects of any shape (module docstring; no exact check).

    ``solve``: ``select_pose`` with the radii (passed in by ``select_pose(design, object=...)``).
    """
    select_pose = solve
    t0, design, prepared, r_min, r_max, condition = _start(design, object, condition)
    base = select_pose(design, r_min=r_min, r_max=r_max, foam=foam, max_strain=max_strain,
                       condition=condition, **kw)
    s = design.max_strain if max_strain is None else max_strain
    pls = _place_all(design, prepared, base.q1, base.q2, base.foam, s)
    if _all_placed(pls, prepared) or not base.feasible:
        return _answer(base, prepared, pls, 1, t0)
    return _fallback(design, prepared, base, pls, s, condition, False, None, {}, t0)
