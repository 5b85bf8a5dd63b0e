"""codesign: the hand's dimensions and one foam for a set of object ranges (mm, deg).

Independent figures: a brute-force grid over two varied keys (``optimize`` per range at
each grid design, foam fixed); ``optimize`` per range when nothing is varied; the
reference path (``check_pose``) at the returned design read back from its file; the
exact check's grasp ranges for the cover.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from cagegrasp.design.bounds import VECTOR_KEYS, design_at, load_bounds, parse_bounds
from cagegrasp.design.hand import HandDesign, load_design
from cagegrasp.exceptions import InvalidParameterError, UnknownKeyError
from cagegrasp.kinematics.parametric import design_vector
from cagegrasp.kinematics.quantities import check_pose
from cagegrasp.optimize.codesign import AGREE, codesign, parse_objects
from cagegrasp.optimize.codesign_nlp import design_map
from cagegrasp.optimize.optimizer import optimize

BASE = load_design("maeda2012")


def test_design_map_is_the_design_vector_of_the_design():
    # the NLP's d = A V + b against the Pinocchio model's design vector at random designs
    A, b = design_map(BASE)
    rng = np.random.default_rng(3)
    for _ in range(5):
        v = np.array([70, 40, 45, 35, 30, 36, 20]) * rng.uniform(0.8, 1.2, 7)
        np.testing.assert_allclose(A @ v + b, design_vector(design_at(BASE, v)), atol=1e-15)


def test_optimum_at_least_a_brute_force_grid_over_two_keys():
    bounds = {"finger_base_radius": [68.0, 78.0], "foam": [15.0, 35.0]}
    ranges = [(40.0, 45.0), (50.0, 52.0)]
    res = codesign(BASE, parse_bounds(bounds, BASE), objects=ranges, starts=8, exact=False)
    grid = -np.inf
    for rho0, foam in itertools.product(np.linspace(68, 78, 6), np.linspace(15, 35, 6)):
        d = BASE.replace(finger_base_radius=float(rho0), foam=float(foam))
        worst = min(optimize(d, r_min=lo, r_max=hi, foam=float(foam), tie_break=False,
                              certify=False).margin
                    for lo, hi in ranges)
        grid = max(grid, worst)
    assert res.margin >= grid - 1e-6, (res.margin, grid)
    assert res.feasible
    assert 68.0 - 1e-9 <= res.design.finger_base_radius <= 78.0 + 1e-9
    assert res.design.link_width == BASE.link_width   # not varied
    assert [(r.r_min, r.r_max) for r in res.ranges] == ranges


def test_margins_are_the_reference_at_the_written_design(tmp_path):
    b = load_bounds("design/codesign-example.toml", BASE)
    res = codesign(BASE, b, cover=(35.0, 55.0), poses=2, starts=8, exact=True)
    path = tmp_path / "design.toml"
    res.design.save(path)
    d = HandDesign.load(path)
    worst = np.inf
    for r in res.ranges:
        ref = check_pose(d, r.q1, r.q2, r_min=r.r_min, r_max=r.r_max)
        for k in ref.margins:
            assert r.margins[k] == pytest.approx(ref.margins[k], abs=1e-9)
        worst = min(worst, ref.margin)
    # the joint NLP's value (CasADi rows) against the reference margins
    assert res.nlp_margin == pytest.approx(worst, abs=1e-4) or worst > res.nlp_margin
    assert res.margin == pytest.approx(worst, abs=1e-12)
    # the cover: contiguous ranges from 35 to 55 mm, each certified by the exact check
    assert res.ranges[0].r_min == 35.0 and res.ranges[-1].r_max == 55.0
    assert res.ranges[0].r_max == pytest.approx(res.ranges[1].r_min, abs=1e-6)
    if res.certified:
        for r in res.ranges:
            lo, hi = r.exact["grasp_range"]
            assert lo - r.exact["bound"] < r.r_min and r.r_max <= hi + r.exact["bound"]
    # every manufacturing constraint and bound
    assert d.link_thickness <= d.finger_base_radius + 1e-9
    assert d.link_lengths[0] >= d.link_thickness / 2 - 1e-9
    for j, key in enumerate(VECTOR_KEYS):
        v = [d.finger_base_radius, *d.link_lengths, d.link_thickness, d.link_width, d.foam][j]
        assert b.lo[j] - 1e-7 <= v <= b.hi[j] + 1e-7, key


@pytest.mark.parametrize("condition", ["sound", "paper"])
def test_nothing_to_vary_equals_per_range_optimize(condition):
    ranges = [(40.0, 45.0), (50.0, 52.0), (36.0, 38.0)]
    res = codesign(BASE, parse_bounds({}, BASE), objects=ranges, starts=4, exact=False,
                   condition=condition)
    assert res.condition == condition
    per = [optimize(BASE, r_min=lo, r_max=hi, foam=BASE.foam, certify=False, condition=condition)
           for lo, hi in ranges]
    assert res.varied == ()
    assert res.design.foam == BASE.foam
    assert [(r.r_min, r.r_max) for r in res.ranges] == ranges
    assert res.nlp_margin == pytest.approx(min(p.margin for p in per), abs=1e-6)
    for r, p in zip(res.ranges, per):
        assert r.margin == pytest.approx(p.margin, abs=1e-6)


def test_infeasible_cover_gets_advice_naming_what_limits_it():
    b = parse_bounds({"finger_base_radius": [70.0, 75.0], "link_width": [30.0, 36.0]}, BASE)
    res = codesign(BASE, b, cover=(25.0, 60.0), poses=1, starts=4, exact=False)
    assert not res.feasible and res.margin < 0
    worst = min(res.ranges, key=lambda r: r.margin)
    ref = check_pose(res.design, worst.q1, worst.q2, r_min=25.0, r_max=60.0)
    assert f"limited by {ref.limiting}" in res.advice
    assert "cover [25, 60] mm" in res.advice
    for key, side in res.at_bounds.items():
        assert f"{key} at its {side}" in res.advice
    # the side gap: 25 mm is below half the base links' gap for every design in the bounds
    assert ref.limiting == "side" and "R_min must exceed" in res.advice


@pytest.mark.parametrize("data, key", [
    ({"link_length": [30, 40]}, "link_length"),
    ({"foam": [30, 10]}, "foam"),
    ({"link_width": [-1, 10]}, "link_width"),
    ({"foam": [-2, 10]}, "foam"),
    ({"finger_base_radius": [60, 120]}, "finger_base_radius"),
    ({"link_lengths": [[30, 40], [30, 40]]}, "link_lengths"),
    ({"link_lengths": [[30, 40], [30, "x"], 20]}, "link_lengths[1]"),
    ({"link_thickness": [80, 90], "finger_base_radius": [60, 70]}, "link_thickness"),
])
def test_bad_bounds_name_the_key(data, key):
    with pytest.raises((InvalidParameterError, UnknownKeyError)) as err:
        parse_bounds(data, BASE)
    assert key in str(err.value)


def test_objects_spec():
    assert parse_objects("20-25,30,40-45") == ((20.0, 25.0), (30.0, 30.0), (40.0, 45.0))
    for bad in ("20-", "a", "25-20", "0", "20,,30"):
        with pytest.raises(InvalidParameterError, match="--objects"):
            parse_objects(bad)
