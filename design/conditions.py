"""The paper's closed-form conditions as pure functions of their inputs.

Planar case, three disc robots (Section III, conditions (16)-(21)) and the
spatial sufficient condition of the three-fingered hand (Section IV, (22)-(25)),
with the fit condition of docs/geometry.md section 4. All lengths in millimetres,
angles in radians inside, degrees where reported.

Every function takes plain floats (or, :func:`base_side_gap`, a design's
numbers) and returns plain floats or booleans; the input checks live in
:mod:`cagegrasp.design.hand`, :mod:`cagegrasp.design.planar` and the CLI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

    from cagegrasp.design.hand import HandDesign

    #: a length (mm): a float, or a numpy array of them (elementwise)
    Length = float | np.ndarray

SQRT3 = math.sqrt(3.0)


# --------------------------------------------------------------------------- planar
def distance_condition(d: float, r_rigid: float, radius: float) -> bool:
    """Condition (16): ``2 r_rigid <= d < 2 (R_obj + r_rigid)`` for one pair."""
    return 2.0 * r_rigid <= d < 2.0 * (radius + r_rigid)


def sector_angle(d: float, r_body: float, radius: float) -> float:
    """Central angle (18) / (20): ``theta = 2 acos(d / (2 (R_obj + r)))`` (rad).

    With ``r = r_rigid`` this is ``theta_ij`` of (18), with ``r = r_soft`` it is
    ``theta'_ij`` of (20). Where the grown discs do not overlap
    (``d >= 2 (R_obj + r)``) the sector is empty and the angle is 0.
    """
    c = d / (2.0 * (radius + r_body))
    if c >= 1.0:
        return 0.0
    return 2.0 * math.acos(max(-1.0, c))


@dataclass(frozen=True)
class Planar21:
    """Condition (21) evaluated for three disc robots.

    Attributes:
        distances_ok: (16) for all three pairs.
        theta: ``theta_12 + theta_23 + theta_31`` of (17) (rad).
        theta_soft: ``theta'_12 + theta'_23 + theta'_31`` of (19) (rad).
        caging: the rigid-part caging condition, (16) and (17).
        soft: the soft-part deformation condition (19).
        holds: condition (21), caging and soft together.
    """

    distances_ok: bool
    theta: float
    theta_soft: float
    caging: bool
    soft: bool
    holds: bool


def condition_21(r_rigid: float, r_soft: float, radius: float,
                 d12: float, d23: float, d31: float) -> Planar21:
    """Condition (21): planar caging-based grasping by three disc robots.

    ``2 r_rigid <= d_ij < 2 (R + r_rigid)`` for every pair (16),
    ``sum theta_ij <= pi`` (17) and ``sum theta'_ij > pi`` (19).
    """
    ds = (d12, d23, d31)
    dist_ok = all(distance_condition(d, r_rigid, radius) for d in ds)
    theta = sum(sector_angle(d, r_rigid, radius) for d in ds)
    theta_soft = sum(sector_angle(d, r_soft, radius) for d in ds)
    caging = dist_ok and theta <= math.pi
    soft = theta_soft > math.pi
    return Planar21(dist_ok, theta, theta_soft, caging, soft, caging and soft)


# --------------------------------------------------------------------------- spatial
def tip_margin(radius_min: float, d_tip: float) -> float:
    """Margin of (22), ``d_tip < sqrt(3) R``: ``R_min - d_tip / sqrt(3)`` (mm)."""
    return radius_min - d_tip / SQRT3


def side_margin(radius_min: float, L: float) -> float:
    """Margin of (23), ``L < 2 R``: ``R_min - L / 2`` (mm)."""
    return radius_min - 0.5 * L


def soft_margin(radius_min: float, D: float, a: float) -> float:
    """Margin of (24), ``sqrt(3) (a + R) > D``: ``R_min - (D / sqrt(3) - a)`` (mm)."""
    return radius_min - (D / SQRT3 - a)


def fit_margin(radius_max: float, R_fit: float) -> float:
    """Margin of the fit condition ((12), (13) with the foam compressed): ``R_fit - R_max``."""
    return R_fit - radius_max


def condition_25_threshold(d_tip: float, L: float, D: float, a: float) -> float:
    """The right-hand side of (25): ``max(d_tip / sqrt(3), L / 2, D / sqrt(3) - a)`` (mm)."""
    return max(d_tip / SQRT3, 0.5 * L, D / SQRT3 - a)


def base_side_gap(design: HandDesign) -> float:
    """``L_base = sqrt(3) (rho0 - thickness/2) - width/2`` (mm) of a :class:`~cagegrasp.design.hand.HandDesign`.

    The side gap between the inner faces of the vertical base links. They are
    vertical at every pose, so ``L >= L_base`` everywhere, the side margin is at
    most ``R_min - L_base / 2`` (the side cap) and ``R_min <= L_base / 2`` is
    infeasible at every pose (docs/geometry.md section 5).
    """
    return SQRT3 * (design.finger_base_radius - design.half_thickness) - 0.5 * design.link_width


def soft_sound_margin(radius_min: float, S_axis: float) -> float:
    """Margin of the sound soft condition: ``R_min - S_axis`` (mm).

    ``S_axis`` is the largest ball on the hand axis, anywhere between the palm
    and the tip opening, clear of every rigid and soft body
    (:mod:`cagegrasp.kinematics.soft_sound`; docs/geometry.md section 4).
    """
    return radius_min - S_axis


#: The optimiser's four margin slots, in the tie order; ``soft`` is the soft
#: condition in force (:data:`CONDITIONS`).
MARGIN_NAMES = ("tip", "side", "soft", "fit")
#: Every margin a result reports (mm).
ALL_MARGINS = ("tip", "side", "soft", "soft_sound", "fit")
#: The margins that decide a condition: ``sound`` (the default: the soft part by
#: ``soft_sound``, certified by the exact check) or ``paper`` (condition (25) with
#: the fit condition, (24) at ``h_star``).
CONDITIONS = {"sound": ("tip", "side", "soft_sound", "fit"), "paper": ("tip", "side", "soft", "fit")}
DEFAULT_CONDITION = "sound"


def margins(radius_min: Length, radius_max: Length, d_tip: Length, L: Length, D: Length, a: Length,
            R_fit: Length, S_axis: Length | None = None) -> dict:
    """The margins of docs/geometry.md section 4 (mm), keyed tip, side, soft, fit and,
    with ``S_axis``, soft_sound. Plain floats or numpy arrays (elementwise)."""
    out = {
        "tip": tip_margin(radius_min, d_tip),
        "side": side_margin(radius_min, L),
        "soft": soft_margin(radius_min, D, a),
        "fit": fit_margin(radius_max, R_fit),
    }
    if S_axis is not None:
        out["soft_sound"] = soft_sound_margin(radius_min, S_axis)
    return {k: out[k] for k in ALL_MARGINS if k in out}


def slots(margin_values: dict, condition: str) -> dict:
    """The four :data:`MARGIN_NAMES` slots of a condition: ``soft`` is its soft margin."""
    names = CONDITIONS[condition]
    return {slot: margin_values[name] for slot, name in zip(MARGIN_NAMES, names)}


def limiting(margin_values: dict, names: tuple = MARGIN_NAMES) -> str:
    """The name of the smallest of ``names`` (ties: the first in that order)."""
    return min(names, key=lambda k: (margin_values[k], names.index(k)))
