"""The planar formation of Section III in closed form: three disc robots, equilateral.

For an equilateral formation of side ``d`` the three angles (18) are equal, so
``sum theta = 6 acos(d / (2 (R + r_rigid)))`` and (17), ``sum theta <= pi``,
reads ``acos(.) <= pi/6``, i.e. ``d >= sqrt(3) (R + r_rigid)``; likewise (19)
reads ``d < sqrt(3) (R + r_soft)``. With ``r_soft = r_rigid + foam`` and the
object radius anywhere in ``[R_min, R_max]``, condition (21) becomes three
margins, in mm of object radius (each is how far ``R`` may move before the
condition fails, as the hand's margins of docs/geometry.md section 4):

* ``side = R_min - (d/2 - r_rigid)``: (16), the object cannot pass between two robots;
* ``soft = R_min - (d/sqrt(3) - r_rigid - foam)``: (19), the soft parts fill the cage;
* ``fit = (d/sqrt(3) - r_rigid) - R_max``: (17), the largest object fits in the cage;

and the constraint ``d >= 2 r_rigid`` (16, the rigid parts do not overlap).
Only ``soft`` depends on the foam and it increases with it, so ``foam* =
foam_max`` (which is also the lexicographic choice: nothing decreases). In
``d``, ``side`` and ``soft`` decrease and ``fit`` increases, so the max-min is
where ``fit`` meets the smaller of the other two, ``d* = max(2 r_rigid,
min(d_1, d_2))`` with ``d_1 = (R_min + R_max + 2 r_rigid) / (1/2 + 1/sqrt(3))``
(side = fit) and ``d_2 = sqrt(3) (R_min + R_max + 2 r_rigid + foam) / 2``
(soft = fit). The answer is checked against
:func:`cagegrasp.design.conditions.condition_21` at both ends of the range.
"""

from __future__ import annotations

import math
import time

from cagegrasp.design.conditions import condition_21
from cagegrasp.design.hand import check_finite, check_positive
from cagegrasp.design.validate import pair
from cagegrasp.exceptions import InvalidParameterError, SolverError
from cagegrasp.kinematics.quantities import validate_range
from cagegrasp.optimize.result import Result, summarise

SQRT3 = math.sqrt(3.0)
PLANAR_MARGINS = ("side", "soft", "fit")


def planar_margins(d: float, r_rigid: float, foam: float, r_min: float, r_max: float) -> dict:
    """The margins (mm) of (16), (19) and (17) for the equilateral side ``d`` (module docstring)."""
    return {"side": r_min - (0.5 * d - r_rigid),
            "soft": r_min - (d / SQRT3 - r_rigid - foam),
            "fit": (d / SQRT3 - r_rigid) - r_max}


def optimize_planar(r_rigid: float, radius: float | None = None, r_min: float | None = None,
                    r_max: float | None = None,
                    foam_bounds: tuple[float, float] | None = None) -> Result:
    """The equilateral distance and foam that maximise the margin of condition (21).

    Args:
        r_rigid: radius of each robot's rigid disc (mm).
        radius: the object radius (mm), or ``r_min`` and ``r_max``.
        foam_bounds: the foam thicknesses allowed (mm); default ``[0, r_rigid]``.
    """
    t0 = time.perf_counter()
    r = check_positive("r_rigid", r_rigid)
    lo, hi = validate_range(radius, r_min, r_max)
    if foam_bounds is None:
        foam_bounds = (0.0, r)
    foam_bounds = pair("foam_bounds", foam_bounds)
    f_lo, f_hi = (check_finite(f"foam_bounds[{i}]", v) for i, v in enumerate(foam_bounds))
    if f_lo < 0.0 or f_lo > f_hi:
        raise InvalidParameterError("foam_bounds", [f_lo, f_hi], "need 0 <= MIN <= MAX (mm)")
    foam = f_hi
    d1 = (lo + hi + 2.0 * r) / (0.5 + 1.0 / SQRT3)
    d2 = SQRT3 * (lo + hi + 2.0 * r + foam) / 2.0
    d = max(2.0 * r, min(d1, d2))
    m = planar_margins(d, r, foam, lo, hi)
    margin, limiting, active = summarise(m, PLANAR_MARGINS)
    feasible = margin > 0.0
    ends = [condition_21(r, r + foam, R, d, d, d) for R in (lo, hi)]
    if feasible and not all(c.holds for c in ends):  # pragma: no cover - a derivation error
        raise SolverError("closed form disagrees with condition (21)", status="closed_form")
    text = None if feasible else planar_advice(r, foam, lo, hi, m, limiting, d)
    return Result(None, None, d, foam, m, margin, active, feasible, limiting, "closed_form", 0,
                  time.perf_counter() - t0, lo, hi, text)


def planar_advice(r: float, foam: float, lo: float, hi: float, m: dict, limiting: str,
                  d: float) -> str:
    """What would make an infeasible formation feasible (mm)."""
    from cagegrasp.optimize.advice import range_change

    change = range_change(lo, hi, -min(m["side"], m["soft"]), -m["fit"])
    why = {"side": "the object passes between two robots (16)",
           "soft": f"the foam ({foam:g} mm) is too thin to fill the cage (19)",
           "fit": "the largest object does not fit in the cage (17)"}[limiting]
    return (f"at the best distance {d:.2f} mm {why} (margin {m[limiting]:.2f} mm); the range "
            f"{lo:g} to {hi:g} mm is too wide for r_rigid {r:g} mm: it becomes feasible with "
            + " and ".join(change) + (" or thicker foam" if limiting == "soft" else "") + ".")
