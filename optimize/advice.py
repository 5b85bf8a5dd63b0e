"""What would make an infeasible request feasible, in the user's terms (mm).

Each margin moves one for one with one end of the range (docs/geometry.md
section 4): ``tip``, ``side`` and ``soft`` with ``R_min``, ``fit`` with ``R_max``.
So at the optimiser's best pose, ``R_min > R_min - min(tip, side, soft)`` and
``R_max < R_max + fit`` make every margin positive; that is the advice, with the
design change that moves the failing quantity. The side gap has a bound that
holds at every pose: the vertical base links give ``gap(h) = L_base =
sqrt(3) (rho0 - t/2) - w/2`` on ``[0, l0]`` whatever the joint angles, so
``L >= L_base`` and ``R_min > L_base / 2`` is necessary
(:func:`cagegrasp.design.conditions.base_side_gap`).
"""

from __future__ import annotations

from cagegrasp.design.conditions import CONDITIONS, base_side_gap
from cagegrasp.optimize.problem import Request

#: What changes a limiting condition, per margin (the advice of infeasible answers).
FIXES = {
    "tip": "the tip opening d_tip/sqrt(3) is too wide: allow the fingers to close further "
           "(raise the q1/q2 limits) or lengthen the distal link",
    "side": "the side gap L/2 between adjacent fingers is too wide: widen the links or move "
            "the fingers in",
    "soft": "the soft parts leave too much room (D/sqrt(3) - a): allow thicker foam "
            "(foam_bounds) or move the fingers in",
    "soft_sound": "the soft parts leave too much room on the hand axis (S_axis): allow thicker "
                  "foam (foam_bounds) or move the fingers in",
    "fit": "the largest sphere that fits in the cage (R_fit) is too small: allow thinner or "
           "more compressible foam (max_strain), open the joint limits or lengthen the links",
}


def advice(req: Request, margins: dict, limiting: str) -> str:
    """Advice for the best (negative-margin) pose of an infeasible request."""
    parts = []
    l_base = base_side_gap(req.design)
    if req.r_min <= l_base / 2.0:
        parts.append(f"R_min must exceed {l_base / 2.0:.2f} mm: the side gap of this hand is "
                     f"{l_base:.2f} mm at any pose; widen the links or move the fingers in")
    change = range_change(req.r_min, req.r_max,
                          -min(margins["tip"], margins["side"], _soft(req, margins)), -margins["fit"])
    if change and not (parts and limiting == "side"):
        parts.append(f"limited by {limiting} ({margins[limiting]:.2f} mm at the best pose, which "
                     f"becomes feasible with {' and '.join(change)}): {FIXES[limiting]}")
    return "; ".join(parts) + "."


def range_change(r_min: float, r_max: float, lo_need: float, hi_need: float) -> list[str]:
    """How the object range would have to change (mm): every lower-end margin grows
    one-for-one with ``R_min`` and the fit margin with ``-R_max`` (docs/geometry.md section 4)."""
    change = []
    if lo_need > 0.0:
        change.append(f"R_min above {r_min + lo_need:.2f} mm")
    if hi_need > 0.0:
        change.append(f"R_max below {r_max - hi_need:.2f} mm")
    return change


def _soft(req: Request, margins: dict) -> float:
    """The soft margin of the request's condition (``soft_sound`` or the paper's ``soft``)."""
    return margins[CONDITIONS[req.condition][2]] if req.condition in CONDITIONS else margins["soft"]
