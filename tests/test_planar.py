"""The planar system of Section III and condition (21)."""

import math

import pytest

from cagegrasp.design.conditions import condition_21, sector_angle
from cagegrasp.design.planar import DiscSystem, equilateral
from cagegrasp.exceptions import InvalidParameterError, TriangleInequalityError


def sector_angle_from_intersections(d, rho):
    """Second method for (18): the angle, at one centre, between the two intersection
    points of two circles of radius rho whose centres are d apart."""
    if d >= 2 * rho:
        return 0.0
    half_chord = math.sqrt(rho ** 2 - (d / 2) ** 2)
    return 2 * math.atan2(half_chord, d / 2)


@pytest.mark.parametrize("d,r,R", [(600, 168, 150), (600, 198, 150), (400, 100, 120), (639, 168, 150)])
def test_sector_angle_matches_intersection_geometry(d, r, R):
    assert sector_angle(d, r, R) == pytest.approx(sector_angle_from_intersections(d, R + r), abs=1e-12)


def test_section_3b_holds_and_only_cages_without_foam():
    # Section III-B: r_rigid 168, r_soft 198, R_obj 150, d_ij 600 mm.
    s = equilateral(168.0, 198.0, 600.0).condition_21(150.0)
    theta = 3 * sector_angle_from_intersections(600, 318)
    theta_soft = 3 * sector_angle_from_intersections(600, 348)
    assert s.theta == pytest.approx(theta, abs=1e-12)
    assert math.degrees(s.theta) == pytest.approx(116.22, abs=0.01)
    assert math.degrees(s.theta_soft) == pytest.approx(182.70, abs=0.01)
    assert s.theta_soft == pytest.approx(theta_soft, abs=1e-12)
    assert s.caging and s.soft and s.holds
    n = equilateral(168.0, 168.0, 600.0).condition_21(150.0)
    assert n.caging and not n.soft and not n.holds


def test_distance_condition_16():
    # d >= 2 (R + r_rigid): the object escapes between two robots, no caging.
    assert not condition_21(168, 198, 150, 636, 600, 600).caging
    # d < 2 r_rigid: the rigid parts would penetrate each other.
    assert not condition_21(168, 198, 150, 330, 600, 600).distances_ok


def test_centres_realise_the_distances():
    s = DiscSystem(100, 120, 300, 350, 400)
    c = s.centres()
    d = lambda i, j: math.dist(c[i], c[j])  # noqa: E731
    assert (d(0, 1), d(1, 2), d(2, 0)) == pytest.approx((300, 350, 400), abs=1e-9)


def test_triangle_inequality_and_fields():
    with pytest.raises(TriangleInequalityError, match="triangle inequality"):
        DiscSystem(168, 198, 600, 600, 1200)
    with pytest.raises(InvalidParameterError, match="r_soft"):
        DiscSystem(168, 150, 600, 600, 600)
    with pytest.raises(InvalidParameterError, match="d12"):
        DiscSystem(168, 198, float("nan"), 600, 600)
    with pytest.raises(InvalidParameterError, match="radius"):
        equilateral(168, 198, 600).condition_21(-1.0)
