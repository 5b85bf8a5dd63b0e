"""codesign: the hand's dimensions and one foam for a set of object ranges (mm, deg).

Independent figures: a brute-force grid over two varied keys (``optimize`` per range at
each grid design, foam fixed); when nothing is varied, a 1-degree grid of poses (below)
and the closed-form side cap (above); the optimiser's
piece evaluation (the second path, not the reference codesign reports) at the returned
design read back from its file; the exact check run by the test at the cover's poses.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from cagegrasp.design.bounds import VECTOR_KEYS, design_at, load_bounds, parse_bounds
from cagegrasp.design.conditions import base_side_gap, margins, slots
from cagegrasp.design.hand import HandDesign, load_design
from cagegrasp.exceptions import InvalidParameterError, UnknownKeyError
from cagegrasp.kinematics.exact import exact_grasp_range
from cagegrasp.kinematics.parametric import design_vector
from cagegrasp.kinematics.quantities import batch_quantities, check_pose
from cagegrasp.optimize.codesign import AGREE, codesign, parse_objects
from cagegrasp.optimize.codesign_nlp import design_map
from cagegrasp.optimize.evaluate import fast_quantities
from cagegrasp.optimize.optimizer import all_margins_of, optimize
from cagegrasp.optimize.problem import Request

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
        # the second path (the optimiser's piece evaluation, not the reference codesign reports)
        # at the design read back from its file
        fq = fast_quantities(d, np.array([r.q1]), np.array([r.q2]), np.array([d.foam]), d.max_strain)
        fast = all_margins_of(fq, Request(d, r.r_min, r.r_max, (d.foam, d.foam), d.max_strain, "sound"))
        for k, v in fast.items():
            assert r.margins[k] == pytest.approx(v, abs=1e-6), k
        worst = min(worst, min(v for k, v in fast.items() if k != "soft"))  # the sound slots
    # the joint NLP's value (CasADi rows) and the margins at the answer agree both ways
    assert abs(res.nlp_margin - worst) <= AGREE + 1e-6, (res.nlp_margin, worst)
    assert res.margin == pytest.approx(worst, abs=1e-6)
    # the cover: contiguous ranges from 35 to 55 mm, each certified by the exact check
    assert res.ranges[0].r_min == 35.0 and res.ranges[-1].r_max == 55.0
    assert res.ranges[0].r_max == pytest.approx(res.ranges[1].r_min, abs=1e-6)
    assert res.feasible and res.certified  # this cover is feasible: its checks always run
    for r in res.ranges:  # the exact check run here, at the written design and pose
        ex = exact_grasp_range(d, r.q1, r.q2, d.foam, d.max_strain, tolerance=0.25)
        assert ex.verdict(r.r_min, r.r_max) == "holds", (r, ex.to_json(r.r_min, r.r_max))
        lo, hi = ex.to_json(r.r_min, r.r_max)["grasp_range"]
        assert lo - ex.bound < r.r_min and r.r_max <= hi + ex.bound
    # every manufacturing constraint and bound
    assert d.link_thickness <= d.finger_base_radius + 1e-9
    assert d.link_lengths[0] >= d.link_thickness / 2 - 1e-9
    for j, key in enumerate(VECTOR_KEYS):
        v = [d.finger_base_radius, *d.link_lengths, d.link_thickness, d.link_width, d.foam][j]
        assert b.lo[j] - 1e-7 <= v <= b.hi[j] + 1e-7, key


@pytest.mark.parametrize("condition", ["sound", "paper"])
def test_nothing_to_vary_lies_between_a_pose_grid_and_the_side_cap(condition):
    ranges = [(40.0, 45.0), (50.0, 52.0), (36.0, 38.0)]
    res = codesign(BASE, parse_bounds({}, BASE), objects=ranges, starts=4, exact=False,
                   condition=condition)
    assert res.condition == condition
    assert res.varied == ()
    assert res.design.foam == BASE.foam
    assert [(r.r_min, r.r_max) for r in res.ranges] == ranges
    # a second method: the margins on a 1-degree grid of poses over the joint limits
    # (vectorised reference quantities), whose best applicable, collision-free pose bounds the
    # optimum from below; the closed-form side cap R_min - L_base / 2 bounds it from above
    q1, q2 = np.meshgrid(np.arange(BASE.q1_limits[0], BASE.q1_limits[1] + 0.5, 1.0),
                         np.arange(BASE.q2_limits[0], BASE.q2_limits[1] + 0.5, 1.0))
    bq = batch_quantities(BASE, q1.ravel(), q2.ravel())
    ok = bq.applicable & bq.collision_free
    for r in res.ranges:
        m = slots(margins(r.r_min, r.r_max, bq.d_tip, bq.L, bq.D, bq.a, bq.R_fit, bq.S_axis),
                  condition)
        grid = np.max(np.where(ok, np.min(np.stack(list(m.values())), axis=0), -np.inf))
        cap = r.r_min - 0.5 * base_side_gap(BASE)
        assert grid - 1e-6 <= r.margin <= cap + 1e-6, (r, grid, cap)
    assert res.nlp_margin == pytest.approx(min(r.margin for r in res.ranges), abs=1e-5)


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
        with pytest.raises(InvalidParameterError, match="^objects = "):  # the library's name
            parse_objects(bad)
