"""The exact grasp range of the three-fingered hand, with an error bound (mm, deg).

The public face of the exact check (docs/geometry.md section 6; the paper's
formulation (10), which Section V calls very difficult to derive in closed
form). For a sphere of radius ``R`` against the hand at one pose:

* ``E``: the escape threshold, the bottleneck value of the cage's anchor on the
  bare rigid bodies (cuboids, knuckles, palm); radii ``<= E`` can leave.
* ``F``: the fit end, the largest sphere in the cage pocket ``Q`` clear of the
  effective rigid bodies (cuboids with the incompressible foam
  ``(1 - max_strain) foam``, knuckles, palm).
* ``S`` (``soft_sup``): the largest sphere in ``Q`` clear of the rigid plus soft
  bodies (foam undeformed); above ``E`` it is the top of the largest soft pocket
  in the cage.
* the rigid caging range ``(E, F]`` and the exact grasp range ``(max(E, S), F]``.

The cage pocket ``Q`` is the pocket around the hand axis between the palm and
the tip opening, where the object is placed (condition (6)): the anchor is the
point of the axis segment ``0 <= z <= h_open`` farthest from the rigid bodies,
and ``Q`` the component of ``{dist > E}`` that holds it. See
:mod:`cagegrasp.kinematics.exact.core` for the argument and
:mod:`cagegrasp.kinematics.exact.composite` for the bounds.

Symmetry: the hand is invariant under the rotations by 120 deg about the axis
and the reflections in the planes through the axis at multiples of 60 deg, so a
path can be folded into the wedge ``120 <= azimuth <= 180 deg`` (from finger 1's
flexion plane to the bisector plane ``y = 0`` between fingers 1 and 2) without
changing any distance; the grids cover the box ``x <= 0, y >= 0`` around that
wedge only (its mirror planes are walls). The side gap's saddle lies on the grid
plane ``y = 0``, so its fine box is thin.
The domain ends where the escape value is known: beyond the largest horizontal
radius of the rigid bodies, above their top and, outside the palm, below the
lowest body (moving outward, up or down there never brings a body closer).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cagegrasp.design.conditions import condition_25_threshold
from cagegrasp.design.hand import HandDesign, check_positive
from cagegrasp.design.validate import check_tolerance, choice, entry
from cagegrasp.exceptions import InvalidParameterError
from cagegrasp.kinematics.exact.budget import make_budget
from cagegrasp.kinematics.exact.core import CageFigures, CageProblem, solve
from cagegrasp.kinematics.exact.distance import hand_bodies
from cagegrasp.kinematics.quantities import pose_opening, pose_quantities
from cagegrasp.tolerances import EXACT_TOLERANCE

AXIS_STEP = 0.02  #: spacing (mm) of the axis scan that picks the anchor
VERDICTS = ("holds", "fails", "undecided")


@dataclass(frozen=True)
class ExactResult:
    """The exact ranges of one cage (mm).

    Attributes:
        rigid_range: ``(E, F)``, the rigid caging range ``(E, F]``; None when there
            is no cage pocket deeper than the bound or ``F <= E``.
        soft_sup: ``S``, the largest sphere in the cage pocket clear of the rigid
            and soft bodies (clipped at 0); None without a cage pocket.
        grasp_range: ``(lo, hi)`` of the exact grasp range ``(max(E, S), F]``, or
            None when it is empty or there is no cage pocket.
        bound: an error bound (mm) on every figure above: each true value lies
            within ``bound`` of the reported one.
        escape, escape_bound: ``E`` and its own bound; fit, fit_bound: ``F``;
        soft_bound: the bound of ``soft_sup``.
        pocket: a cage pocket deeper than the bound of ``E`` exists at the anchor.
        info: grids, timing (``seconds``) and the method.
    """

    rigid_range: tuple[float, float] | None
    soft_sup: float | None
    grasp_range: tuple[float, float] | None
    bound: float
    escape: float
    escape_bound: float
    fit: float | None
    fit_bound: float
    soft_bound: float
    pocket: bool
    info: dict = field(default_factory=dict, compare=False)

    @property
    def lo(self) -> float:
        """``max(E, S)``: the lower end of the grasp range (mm)."""
        return self.escape if self.soft_sup is None else max(self.escape, self.soft_sup)

    @property
    def hi(self) -> float:
        """``F``, the upper end; ``E`` when there is no pocket (an empty range)."""
        return self.fit if self.pocket and self.fit is not None else self.escape

    @property
    def lo_bound(self) -> float:
        """The bound of ``lo``: that of ``E`` alone where ``S`` is certainly below ``E``."""
        if self.soft_sup is None or self.soft_sup + self.soft_bound < self.escape - self.escape_bound:
            return self.escape_bound
        return max(self.escape_bound, self.soft_bound)

    def verdict(self, r_min: float, r_max: float | None = None) -> str:
        """``"holds"``, ``"fails"`` or ``"undecided"`` for radii ``[r_min, r_max]`` (mm).

        holds: ``r_min > lo + b_lo`` and ``r_max <= hi - b_hi``, so every radius is in
        the true ``(lo, hi]``; fails: ``r_min <= lo - b_lo`` or ``r_max > hi + b_hi``, so
        some radius certainly is not; undecided otherwise: an end of the requested
        range lies within the bound of an end of the exact range. Without a cage
        pocket deeper than the bound the range is empty up to the bound of ``E``:
        radii within it of ``E`` are undecided, all others fail.
        """
        r_min = check_positive("r_min", r_min)
        r_max = r_min if r_max is None else check_positive("r_max", r_max)
        if r_min > r_max:
            raise InvalidParameterError("r_min", r_min, f"must not exceed r_max ({r_max:g} mm)")
        lo, hi, blo = self.lo, self.hi, self.lo_bound
        bhi = self.fit_bound if self.pocket else self.escape_bound
        if r_min <= lo - blo or r_max > hi + bhi:
            return "fails"
        if self.pocket and r_min > lo + blo and r_max <= hi - bhi:
            return "holds"
        return "undecided"

    def to_json(self, r_min: float | None = None, r_max: float | None = None) -> dict:
        """``{"rigid_range", "soft_sup", "grasp_range", "bound", "verdict"}`` (mm).

        ``verdict`` is None when no radius is given; ranges are ``[lo, hi]`` or None.
        """
        v = None if r_min is None else self.verdict(r_min, r_max)
        return {"rigid_range": None if self.rigid_range is None else list(self.rigid_range),
                "soft_sup": self.soft_sup,
                "grasp_range": None if self.grasp_range is None else list(self.grasp_range),
                "bound": self.bound,
                "verdict": v}


def result_from_figures(fig: CageFigures) -> ExactResult:
    """Report each bracket by its midpoint and half-width; assemble the ranges."""
    (L, U) = fig.escape
    E, bE = 0.5 * (L + U), 0.5 * (U - L)
    if not fig.pocket:
        return ExactResult(None, None, None, bE, E, bE, None, 0.0, 0.0, False, dict(fig.info))
    F, bF = 0.5 * (fig.fit[0] + fig.fit[1]), 0.5 * (fig.fit[1] - fig.fit[0])
    s_lo, s_hi = max(fig.soft[0], 0.0), max(fig.soft[1], 0.0)
    S, bS = 0.5 * (s_lo + s_hi), 0.5 * (s_hi - s_lo)
    lo = max(E, S)
    rigid = (E, F) if F > E else None
    grasp = (lo, F) if F > lo else None
    bound = max(bE, bF, bS)
    return ExactResult(rigid, S, grasp, bound, E, bE, F, bF, bS, True, dict(fig.info))


def hand_problem(design: HandDesign, q1_deg: float, q2_deg: float, foam: float | None = None,
                 max_strain: float | None = None) -> CageProblem:
    """The cage of the hand at a pose, on the 60-degree wedge (module docstring).

    Validates the pose like :func:`pose_quantities` (joint limits, foam bounds,
    ``max_strain``, self-collision: :class:`CollisionError`), by :func:`pose_opening`.
    """
    q1, q2, foam, max_strain, h_open = pose_opening(design, q1_deg, q2_deg, foam, max_strain)
    bodies = hand_bodies(design, q1, q2, foam, max_strain)
    r_ext, z_min, z_top = bodies.rigid.extent()
    z_floor = min(0.0, z_min)
    n = max(2, int(math.ceil(h_open / AXIS_STEP)) + 1)
    z = np.linspace(0.0, h_open, n)
    anchor = np.array([0.0, 0.0, z[bodies.rigid.argmax_points(np.stack([0 * z, 0 * z, z], axis=1))]])

    def seeds(grid, f):
        x, y, zz = grid.axes()
        r2 = x[:, None, None] ** 2 + y[None, :, None] ** 2
        out = np.array(np.broadcast_to((r2 >= r_ext ** 2) | (zz[None, None, :] >= z_top), f.shape))
        low = np.flatnonzero(zz <= z_floor)  # below the lowest body: free nodes are distant too
        if low.size:
            out[:, :, low] |= f[:, :, low] > 0
        return out

    lower = np.array([-r_ext, 0.0, z_floor])
    upper = np.array([0.0, r_ext * math.sin(math.pi / 3.0), z_top])
    return CageProblem(3, bodies.rigid, bodies.effective, bodies.soft, seeds, anchor, lower, upper,
                       (2, 0, 2), (0, 3, 2), seeds_level=0.0)


def exact_grasp_range(design: HandDesign, q1_deg: float, q2_deg: float, foam: float | None = None,
                      max_strain: float | None = None, tolerance: float = EXACT_TOLERANCE, *,
                      method: str = "refined", max_memory: float | None = None,
                      max_seconds: float | None = None) -> ExactResult:
    """The exact grasp range of a sphere in the hand at pose ``(q1, q2)`` (deg).

    Args:
        design: the hand; foam (mm) and max_strain default to the design's.
        tolerance: the wanted error bound (mm); the grids are refined until every
            figure's bound meets it where the pocket allows (see ``bound``).
        method: ``"refined"`` (coarse-to-fine) or ``"full"`` (the plain uniform
            grid at the same fine spacing, the benchmark baseline).
        max_memory, max_seconds: the resource budget (bytes, s; default 2 GiB
            and 60 s; :mod:`cagegrasp.kinematics.exact.budget`).

    Raises:
        PoseOutOfLimitsError, InvalidParameterError, CollisionError: as
            :func:`cagegrasp.kinematics.quantities.pose_quantities`.
        ResourceLimitError: the tolerance does not fit the budget (the message
            names the smallest that does); BudgetExceededError: the clock passed
            ``max_seconds`` all the same.
    """
    design, q1_deg, q2_deg, foam, max_strain, tolerance = entry(
        design, q1=q1_deg, q2=q2_deg, foam=foam, max_strain=max_strain, tolerance=tolerance)
    tolerance = check_tolerance(tolerance)
    method = choice("method", method, ("refined", "full"))
    budget = make_budget(max_memory, max_seconds)
    problem = hand_problem(design, q1_deg, q2_deg, foam, max_strain)
    out = result_from_figures(solve(problem, tolerance, method, budget))
    out.info["tolerance"] = tolerance
    return out


def conservatism(design: HandDesign, q1_deg: float, q2_deg: float, foam: float | None = None,
                 max_strain: float | None = None, tolerance: float = EXACT_TOLERANCE, *,
                 result: "ExactResult | None" = None, max_memory: float | None = None,
                 max_seconds: float | None = None) -> dict:
    """How far condition (25) is from exact at a pose (mm).

    ``result``: the pose's :class:`ExactResult` if it is already computed (with
    the same arguments), so that it is not computed twice; ``max_memory``,
    ``max_seconds``: the budget of computing it (:func:`exact_grasp_range`).

    Returns:
        ``{"exact_lo", "condition_25", "difference", "bound", "applicable"}``:
        the exact lower end ``max(E, S)`` of the grasp range, the right-hand side
        ``max(d_tip/sqrt(3), L/2, D/sqrt(3) - a)`` of (25), their difference
        (positive: (25) asks for that much more radius than needed) and the
        bound of ``exact_lo``. ``exact_lo`` and ``difference`` are None without a
        cage pocket.
    """
    design, q1_deg, q2_deg, foam, max_strain, tolerance = entry(
        design, q1=q1_deg, q2=q2_deg, foam=foam, max_strain=max_strain, tolerance=tolerance)
    q = pose_quantities(design, q1_deg, q2_deg, foam, max_strain)
    c25 = condition_25_threshold(q.d_tip, q.L, q.D, q.a)
    res = result if result is not None else exact_grasp_range(
        design, q1_deg, q2_deg, foam, max_strain, tolerance, max_memory=max_memory,
        max_seconds=max_seconds)
    lo = res.lo if res.pocket else None
    return {"exact_lo": lo, "condition_25": c25,
            "difference": None if lo is None else c25 - lo,
            "bound": res.lo_bound, "applicable": q.applicable}
