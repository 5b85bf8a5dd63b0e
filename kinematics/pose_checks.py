"""The collision, palm and domain checks of a pose: one definition for every path.

The reference path (:func:`cagegrasp.kinematics.quantities.batch_quantities`),
the optimiser's fast path (:func:`cagegrasp.optimize.evaluate.fast_quantities`)
and the error messages of :func:`~cagegrasp.kinematics.quantities.pose_quantities`
all decide with these functions (docs/geometry.md sections 3 and 10). Lengths
in mm, angles in degrees; every function works elementwise on numpy arrays.

* **Domain**: every link inclination within ``|beta| <= 80 deg``
  (``beta1 = q1``, ``beta2 = q1 + q2``), the boundary included.
* **Collisions**: ``tip``, the fingertips reach or cross the hand axis
  (``r_tip <= 0``); ``fingers``, adjacent fingers intersect (``min gap < 0``);
  ``palm``, a moving part (links 1 and 2, their knuckles, or their soft parts)
  passes through the palm plane (lowest point below ``-PALM_TOL``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import numpy as np

from cagegrasp.kinematics import geometry as geo
from cagegrasp.tolerances import PALM_TOL

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from cagegrasp.kinematics.backend import Ops, Value

#: Largest link inclination |beta| (deg) for which the sufficient condition applies.
DOMAIN_BETA_DEG = 80.0
#: The collision checks, in the order their messages are reported.
COLLISIONS = ("tip", "fingers", "palm")


def in_domain(q1_deg: ArrayLike, q2_deg: ArrayLike) -> np.ndarray:
    """``|q1| <= 80`` and ``|q1 + q2| <= 80`` (deg), elementwise: the section formulas apply."""
    q1 = np.asarray(q1_deg, dtype=float)
    beta2 = q1 + np.asarray(q2_deg, dtype=float)
    return (np.abs(q1) <= DOMAIN_BETA_DEG) & (np.abs(beta2) <= DOMAIN_BETA_DEG)


def domain_reason(q1_deg: float, q2_deg: float) -> str:
    """Why a pose is outside the domain, or ``""`` inside it."""
    betas = {"beta1 = q1": q1_deg, "beta2 = q1 + q2": q1_deg + q2_deg}
    bad = [f"{k} = {v:g} deg" for k, v in betas.items() if abs(v) > DOMAIN_BETA_DEG]
    return ("" if not bad else
            f"{', '.join(bad)} outside |beta| <= {DOMAIN_BETA_DEG:g} deg, where the "
            "section formulas of (22)-(24) hold")


def palm_low(rigid: Sequence[geo.Rect], knuckles: Sequence[geo.Disc], soft: Sequence[geo.Rect],
             ops: Ops = geo.NP) -> Value:
    """The lowest point (mm) of the moving parts: links 1 and 2, the knuckles, their soft parts.

    ``rigid`` and ``soft`` are finger 0's three cuboids and soft rectangles (half
    thickness ``r_soft``). The lowest point of a soft cylinder is in the flexion
    plane (its end cap's lowest point), so the rectangle's lowest corner is
    exact. Link 0 and its soft part stand on the palm by construction.
    """
    return geo.min_height(list(rigid[1:]) + list(soft[1:]), list(knuckles), ops)


def collisions(r_tip: ArrayLike, min_gap: ArrayLike, min_z: ArrayLike) -> dict:
    """Boolean arrays (True: in collision) keyed :data:`COLLISIONS`."""
    return {"tip": np.asarray(r_tip) <= 0.0, "fingers": np.asarray(min_gap) < 0.0,
            "palm": np.asarray(min_z) < -PALM_TOL}


def collision_free(r_tip: ArrayLike, min_gap: ArrayLike, min_z: ArrayLike) -> np.ndarray:
    """No collision of :data:`COLLISIONS`, elementwise."""
    c = collisions(r_tip, min_gap, min_z)
    return ~(c["tip"] | c["fingers"] | c["palm"])


def collision_reason(d_tip: float, min_gap: float, min_z: float) -> str:
    """The first collision of one pose, in words, or ``""`` if there is none."""
    c = collisions(d_tip, min_gap, min_z)
    if c["tip"]:
        return f"the fingertips reach or cross the hand axis (d_tip = {d_tip:.3f} mm)"
    if c["fingers"]:
        return f"adjacent fingers intersect (smallest gap {min_gap:.3f} mm < 0)"
    if c["palm"]:
        return (f"a link or its foam passes through the palm plane (lowest point z = "
                f"{min_z:.3f} mm)")
    return ""
