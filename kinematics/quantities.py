"""The paper's quantities and the condition check at a pose (mm, deg).

This is the public, numeric face of docs/geometry.md sections 3-4:
:func:`pose_quantities` gives ``d_tip, h_open, L, h_star, D, a, R_fit`` and the
collision and domain checks at one pose; :func:`batch_quantities` the same over
arrays of poses (the optimiser's coarse global step); :func:`pose_opening` the
same checks with the opening ``h_open`` alone (the exact check's); :func:`check_pose` the
four margins of an object range, the design margin, the limiting condition and
the verdict. Joint angles are taken in degrees here and converted once.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from cagegrasp.design.conditions import CONDITIONS, DEFAULT_CONDITION, limiting, margins
from cagegrasp.design.hand import HandDesign, check_finite, check_foam, check_max_strain, check_positive
from cagegrasp.design.validate import entry
from cagegrasp.exceptions import CollisionError, InvalidParameterError, PoseOutOfLimitsError
from cagegrasp.kinematics import geometry as geo
from cagegrasp.kinematics.fit import fit_radius_numeric
from cagegrasp.kinematics.hand_model import hand_model
from cagegrasp.kinematics.pose_checks import (  # noqa: F401
    DOMAIN_BETA_DEG,
    collision_free,
    collision_reason,
    domain_reason,
    in_domain,
    palm_low,
)
from cagegrasp.kinematics.soft_sound import CHAIN_SAMPLES, axis_certificate, axis_samples, cut_distances
from cagegrasp.tolerances import LIMIT_TOL_DEG
from cagegrasp.units import deg_to_rad

if TYPE_CHECKING:
    from collections.abc import Sequence

    from cagegrasp.kinematics.soft_sound import Cut


@dataclass(frozen=True)
class BatchQuantities:
    """Quantities over many poses: every field an array of the poses' shape (mm)."""

    d_tip: np.ndarray
    h_open: np.ndarray
    L: np.ndarray
    h_star: np.ndarray
    D: np.ndarray
    a: np.ndarray
    R_fit: np.ndarray
    z_fit: np.ndarray
    min_gap: np.ndarray
    min_z: np.ndarray
    applicable: np.ndarray
    collision_free: np.ndarray
    #: the on-axis soft clearance (:mod:`~cagegrasp.kinematics.soft_sound`) and its height
    S_axis: np.ndarray = None
    z_soft: np.ndarray = None
    #: the largest distance of the cuts asked for (``-inf`` without cuts)
    cut_clear: np.ndarray = None


#: Poses evaluated together by :func:`batch_quantities`: a larger grid is cut into blocks
#: of this many, whose intermediate arrays (the fit's clearance samples above all) stay
#: in the cache instead of being fetched from fresh memory (1,989 poses of a sweep's grid:
#: 0.72 s in a fresh process as one block, 0.30 s in blocks of 128; identical values).
POSE_BLOCK = 128
#: the reference's fit samples (:func:`~cagegrasp.kinematics.fit.fit_radius_numeric`'s default)
FIT_SAMPLES = 129


def batch_quantities(design: HandDesign, q1_deg: float | np.ndarray, q2_deg: float | np.ndarray,
                     foam: float | np.ndarray | None = None, max_strain: float | None = None,
                     cuts: Sequence[Cut] = ()) -> BatchQuantities:
    """The quantities at arrays of poses (deg) and foam thicknesses (mm), unchecked.

    Poses outside the joint limits are evaluated all the same; ``collision_free``
    and ``applicable`` flag the collision checks and the domain of section 3.
    ``cuts``: :class:`~cagegrasp.kinematics.soft_sound.Cut` whose distances give
    ``cut_clear``. Every pose is evaluated on its own (no figure depends on another
    pose), in blocks of :data:`POSE_BLOCK`.
    """
    q1 = np.asarray(q1_deg, dtype=float)
    q2 = np.asarray(q2_deg, dtype=float)
    shape = np.broadcast_shapes(q1.shape, q2.shape, np.shape(foam) if foam is not None else ())
    q1b, q2b = (np.broadcast_to(x, shape).ravel() for x in (q1, q2))
    foam_b = np.broadcast_to(design.foam if foam is None else np.asarray(foam, float), shape).ravel()
    ms = design.max_strain if max_strain is None else max_strain
    blocks = [_flat_quantities(design, q1b[i:i + POSE_BLOCK], q2b[i:i + POSE_BLOCK],
                               foam_b[i:i + POSE_BLOCK], ms, cuts)
              for i in range(0, max(q1b.size, 1), POSE_BLOCK)]
    return BatchQuantities(**{k: np.reshape(blocks[0][k] if len(blocks) == 1
                                            else np.concatenate([b[k] for b in blocks]), shape)
                              for k in blocks[0]})


def _flat_quantities(design: HandDesign, q1b: np.ndarray, q2b: np.ndarray, foam_b: np.ndarray,
                     ms: float, cuts: Sequence[Cut]) -> dict:
    """:func:`batch_quantities`' fields at flat arrays of poses (deg) and foams (mm)."""
    parts, soft, qs = _section3(design, q1b, q2b, foam_b)
    r_eff = design.half_thickness + (1.0 - ms) * foam_b
    eff = parts.effective(r_eff)   # the fit's samples are the certificate's heights: shared
    shared = axis_samples(qs.h_open, soft, eff, parts.knuckles, CHAIN_SAMPLES, FIT_SAMPLES)
    R_fit, z_fit = fit_radius_numeric(qs.h_open, eff, parts.knuckles, samples=FIT_SAMPLES,
                                      sampled=shared.fit if shared else None)
    cert = axis_certificate(qs.h_open, soft, parts.knuckles, shared=shared)
    cut_clear = (cut_distances(cuts, parts.rigid, soft, parts.knuckles, 0.5 * design.link_width).max(axis=0)
                 * np.ones(q1b.size) if cuts else np.full(q1b.size, -np.inf))
    applicable = in_domain(q1b, q2b)
    min_z = palm_low(parts.rigid, parts.knuckles, soft)
    free = collision_free(qs.r_tip, qs.min_gap, min_z)
    return {k: np.reshape(v, -1) for k, v in dict(
        d_tip=qs.d_tip, h_open=qs.h_open, L=qs.L, h_star=qs.h_star, D=qs.D, a=qs.a,
        R_fit=R_fit, z_fit=z_fit, min_gap=qs.min_gap, min_z=min_z,
        applicable=applicable, collision_free=free, S_axis=cert.value, z_soft=cert.height,
        cut_clear=cut_clear).items()}


def _section3(design: HandDesign, q1b: np.ndarray, q2b: np.ndarray, foam_b: np.ndarray) -> tuple:
    """``(parts, soft, qs)``: the parts at flat arrays of poses (deg) and foams (mm), and
    :func:`cagegrasp.kinematics.geometry.quantities` on them (tip, gaps, opening)."""
    parts = hand_model(design).parts(deg_to_rad(q1b), deg_to_rad(q2b))
    soft = parts.soft(design.half_thickness + foam_b)
    return parts, soft, geo.quantities(parts.rigid, parts.knuckles, soft, design.link_width, geo.NP)


def _validated(design: HandDesign, q1_deg: float, q2_deg: float, foam: float | None,
               max_strain: float | None) -> tuple[float, float, float, float]:
    """``(q1, q2, foam, max_strain)`` of one pose, validated (joint limits, foam bounds,
    ``max_strain`` in (0, 1]); the design's own foam and max_strain where None."""
    q1, q2 = validate_pose(design, q1_deg, q2_deg)
    f = validate_foam(design, foam)
    ms = design.max_strain if max_strain is None else check_max_strain(max_strain)
    return q1, q2, f, ms


def pose_opening(design: HandDesign, q1_deg: float, q2_deg: float, foam: float | None = None,
                 max_strain: float | None = None) -> tuple[float, float, float, float, float]:
    """``(q1, q2, foam, max_strain, h_open)``, validated as by :func:`pose_quantities`.

    The same checks (joint limits, foam bounds, ``max_strain``, collisions) and the
    same opening ``h_open`` (mm) from the same computation, without the figures only
    the conditions read (``R_fit``, the axis certificate ``S_axis``): the exact
    check (:func:`cagegrasp.kinematics.exact.hand.hand_problem`) needs no more.

    Raises:
        PoseOutOfLimitsError, InvalidParameterError, CollisionError: as :func:`pose_quantities`.
    """
    q1, q2, f, ms = _validated(design, q1_deg, q2_deg, foam, max_strain)
    parts, soft, qs = _section3(design, np.array([q1]), np.array([q2]), np.array([f]))
    one = lambda v: float(np.reshape(v, -1)[0])  # noqa: E731
    why = collision_reason(one(qs.d_tip), one(qs.min_gap), one(palm_low(parts.rigid, parts.knuckles, soft)))
    if why:
        raise CollisionError(q1, q2, why)
    return q1, q2, f, ms, one(qs.h_open)


@dataclass(frozen=True)
class PoseQuantities:
    """The quantities of docs/geometry.md section 3 at one pose (mm, deg).

    Attributes:
        q1, q2: the pose (deg); foam (mm); max_strain.
        d_tip: ``sqrt(3) r_tip``, the side of the fingertip triangle (Fig. 11a).
        h_open: height of the fingertip point nearest the axis.
        L: the largest side gap ``max gap(h)`` over ``[0, h_open]`` (Fig. 11b).
        h_star: the height where the gap reaches ``L`` with the largest soft room.
        D, a: centre distance and inner radius of the soft sections at ``h_star``.
        R_fit: the largest sphere on the axis clear of the palm and effective rigid bodies.
        z_fit: the height of that sphere's centre.
        S_axis: the largest ball on the axis between the palm and ``h_open`` clear of
            every rigid and soft body (the sound soft condition); z_soft its height.
        min_gap: the smallest gap over the finger's whole height (collision check).
        applicable: every link inclination within 80 deg; reason says why not.
    """

    q1: float
    q2: float
    foam: float
    max_strain: float
    d_tip: float
    h_open: float
    L: float
    h_star: float
    D: float
    a: float
    R_fit: float
    z_fit: float
    min_gap: float
    applicable: bool
    reason: str
    S_axis: float = math.nan
    z_soft: float = math.nan

    def to_dict(self) -> dict:
        return asdict(self)


def validate_pose(design: HandDesign, q1_deg: float, q2_deg: float) -> tuple[float, float]:
    """Finite angles within the design's joint limits (deg), or an error naming the joint."""
    q1 = check_finite("q1", q1_deg)
    q2 = check_finite("q2", q2_deg)
    for name, value, lim in (("q1", q1, design.q1_limits), ("q2", q2, design.q2_limits)):
        if not lim[0] - LIMIT_TOL_DEG <= value <= lim[1] + LIMIT_TOL_DEG:
            raise PoseOutOfLimitsError(name, value, lim)
    return q1, q2


def validate_foam(design: HandDesign, foam: float | None, field: str = "foam") -> float:
    """A foam thickness within the design's foam bounds (mm)."""
    return design.foam if foam is None else check_foam(field, foam, design.foam_bounds)


def pose_quantities(design: HandDesign, q1_deg: float, q2_deg: float,
                    foam: float | None = None, max_strain: float | None = None,
                    *, check_collision: bool = True) -> PoseQuantities:
    """The quantities at one pose, validated (deg, mm).

    Raises:
        PoseOutOfLimitsError: a joint angle outside the design's limits.
        InvalidParameterError: foam outside its bounds, max_strain outside (0, 1].
        CollisionError: adjacent fingers intersect, the fingertips cross the axis,
            or a link passes through the palm (only if ``check_collision``).
    """
    q1, q2, f, ms = _validated(design, q1_deg, q2_deg, foam, max_strain)
    b = batch_quantities(design, q1, q2, f, ms)
    val = {k: float(getattr(b, k)) for k in ("d_tip", "h_open", "L", "h_star", "D", "a",
                                              "R_fit", "z_fit", "min_gap", "S_axis", "z_soft")}
    why = collision_reason(val["d_tip"], val["min_gap"], float(b.min_z))
    if check_collision and why:
        raise CollisionError(q1, q2, why)
    reason = domain_reason(q1, q2)
    return PoseQuantities(q1, q2, f, ms, applicable=not reason, reason=reason, **val)


@dataclass(frozen=True)
class CheckResult:
    """Margins of the paper's conditions for an object range at one pose (mm).

    Attributes:
        quantities: the pose's quantities.
        r_min, r_max: the object radius range.
        margins: ``tip`` (22), ``side`` (23), ``soft`` (24), ``soft_sound`` (the sound
            soft condition) and ``fit`` (12)-(13).
        margin: the design margin, the smallest of the condition's four.
        limiting: the name of the smallest of them.
        holds: the condition's margins all positive and the condition applicable.
        applicable: the pose lies in the domain of the sufficient condition.
        condition: which margins decide: ``"sound"`` (tip, side, soft_sound, fit) or
            ``"paper"`` (tip, side, soft, fit: condition (25) with the fit condition).
    """

    quantities: PoseQuantities
    r_min: float
    r_max: float
    margins: dict
    margin: float
    limiting: str
    holds: bool
    applicable: bool
    condition: str = DEFAULT_CONDITION

    def to_json(self) -> dict:
        """The JSON contract of ``cagegrasp check`` (docs/cli.md)."""
        q = self.quantities
        out = {k: getattr(q, k) for k in ("d_tip", "L", "D", "a", "h_open", "h_star", "R_fit",
                                          "S_axis", "z_soft")}
        out.update(margins=dict(self.margins), margin=self.margin, limiting=self.limiting,
                   holds=self.holds, applicable=self.applicable, condition=self.condition)
        if not self.applicable:
            out["reason"] = q.reason
        return out


def validate_range(radius: float | None = None, r_min: float | None = None,
                   r_max: float | None = None) -> tuple[float, float]:
    """``(R_min, R_max)`` from a single radius or a range (mm), validated."""
    if radius is not None:
        if r_min is not None or r_max is not None:
            raise InvalidParameterError("radius", radius, "give either radius or r_min and r_max, not both")
        r = check_positive("radius", radius)
        return r, r
    if r_min is None or r_max is None:
        raise InvalidParameterError("r_min/r_max", (r_min, r_max),
                                    "give radius, or both r_min and r_max (mm)")
    lo = check_positive("r_min", r_min)
    hi = check_positive("r_max", r_max)
    if lo > hi:
        raise InvalidParameterError("r_min", lo, f"must not exceed r_max ({hi:g} mm)")
    return lo, hi


def check_condition(condition: str) -> str:
    """A condition's name (:data:`~cagegrasp.design.conditions.CONDITIONS`), or the input error."""
    if not isinstance(condition, str) or condition not in CONDITIONS:
        raise InvalidParameterError("condition", condition, f"must be one of {', '.join(CONDITIONS)}")
    return condition


def check_pose(design: HandDesign, q1_deg: float, q2_deg: float, *, radius: float | None = None,
               r_min: float | None = None, r_max: float | None = None, foam: float | None = None,
               max_strain: float | None = None,
               condition: str = DEFAULT_CONDITION) -> CheckResult:
    """The conditions at one pose: (22)-(25), the sound soft condition and the fit condition.

    ``tip = R_min - d_tip/sqrt(3)``, ``side = R_min - L/2``,
    ``soft = R_min - (D/sqrt(3) - a)``, ``soft_sound = R_min - S_axis``,
    ``fit = R_fit - R_max``; the design margin is the minimum over the
    condition's four (docs/geometry.md section 4): ``soft_sound`` for
    ``"sound"``, ``soft`` for ``"paper"``. Every margin is reported.
    """
    design, q1_deg, q2_deg, radius, r_min, r_max, foam, max_strain = entry(
        design, q1=q1_deg, q2=q2_deg, radius=radius, r_min=r_min, r_max=r_max, foam=foam,
        max_strain=max_strain)
    condition = check_condition(condition)
    lo, hi = validate_range(radius, r_min, r_max)
    q = pose_quantities(design, q1_deg, q2_deg, foam, max_strain)
    m = margins(lo, hi, q.d_tip, q.L, q.D, q.a, q.R_fit, q.S_axis)
    names = CONDITIONS[condition]
    worst = limiting(m, names)
    holds = q.applicable and all(m[k] > 0.0 for k in names)
    return CheckResult(q, lo, hi, m, m[worst], worst, holds, q.applicable, condition)
