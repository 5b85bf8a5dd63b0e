"""The planar system of Section III: three disc robots and a disc object.

Each robot ``i`` is a rigid disc of radius ``r_rigid`` inside a concentric soft
disc of radius ``r_soft`` (``r_rigid <= r_soft``; equality means no foam). The
robots' centres form a triangle with sides ``d12, d23, d31`` (mm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cagegrasp.design.conditions import Planar21, condition_21
from cagegrasp.design.hand import check_positive
from cagegrasp.exceptions import InvalidParameterError, TriangleInequalityError


@dataclass(frozen=True)
class DiscSystem:
    """Three congruent disc robots (Fig. 3a, Fig. 4).

    Attributes:
        r_rigid: radius of each robot's rigid part (mm).
        r_soft: radius of each robot's soft part (mm), at least ``r_rigid``.
        d12, d23, d31: distances between the robots' centres (mm).
    """

    r_rigid: float
    r_soft: float
    d12: float
    d23: float
    d31: float

    def __post_init__(self):
        for key in ("r_rigid", "r_soft", "d12", "d23", "d31"):
            object.__setattr__(self, key, check_positive(key, getattr(self, key)))
        if self.r_soft < self.r_rigid:
            raise InvalidParameterError(
                "r_soft", self.r_soft,
                f"must be at least r_rigid ({self.r_rigid:g} mm): the soft part surrounds the rigid one")
        a, b, c = self.d12, self.d23, self.d31
        if a >= b + c or b >= c + a or c >= a + b:
            raise TriangleInequalityError(a, b, c)

    @property
    def distances(self) -> tuple[float, float, float]:
        return (self.d12, self.d23, self.d31)

    def centres(self) -> np.ndarray:
        """Centres (3, 2) in mm: robot 1 at the origin, robot 2 on +x, robot 3 above.

        The triangle's sides are ``|c1 c2| = d12``, ``|c2 c3| = d23``, ``|c3 c1| = d31``.
        The centroid is moved to the origin.
        """
        d12, d23, d31 = self.distances
        x3 = (d31 ** 2 + d12 ** 2 - d23 ** 2) / (2.0 * d12)
        y3 = math.sqrt(max(d31 ** 2 - x3 ** 2, 0.0))
        c = np.array([[0.0, 0.0], [d12, 0.0], [x3, y3]])
        return c - c.mean(axis=0)

    def condition_21(self, radius: float) -> Planar21:
        """Condition (21) for a disc object of radius ``radius`` (mm)."""
        radius = check_positive("radius", radius)
        return condition_21(self.r_rigid, self.r_soft, radius, *self.distances)


def equilateral(r_rigid: float, r_soft: float, distance: float) -> DiscSystem:
    """Three robots at the vertices of an equilateral triangle of side ``distance`` (mm)."""
    return DiscSystem(r_rigid, r_soft, distance, distance, distance)
