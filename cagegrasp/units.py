"""The one place where degrees/radians and millimetres/metres convert.

Every public function of cagegrasp takes and returns millimetres and degrees
(docs/geometry.md section 11). Radians and metres exist only where Pinocchio,
CasADi's kinematics, URDF and SRDF need them, and every conversion there goes
through these names. The functions accept floats, numpy arrays and CasADi
expressions alike.
"""

from __future__ import annotations

import math
from typing import TypeVar

#: a float, a numpy array or a CasADi expression: the conversions return the same type
Num = TypeVar("Num")

DEG = math.pi / 180.0  #: radians per degree
MM = 1e-3              #: metres per millimetre  # tol-ok: a unit factor
M_TO_MM = 1000.0       #: millimetres per metre


def deg_to_rad(x: Num) -> Num:
    """Degrees to radians."""
    return x * DEG


def rad_to_deg(x: Num) -> Num:
    """Radians to degrees."""
    return x / DEG


def mm_to_m(x: Num) -> Num:
    """Millimetres to metres."""
    return x * MM


def m_to_mm(x: Num) -> Num:
    """Metres to millimetres."""
    return x * M_TO_MM
