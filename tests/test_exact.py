"""The exact check: distance fields, the 2-D and 3-D grasp ranges, their bounds.

Numbers are derived independently of the checker: analytic distances, the
paper's condition (21) (exact for three discs, appendix), the closed-form
geometry of disc formations, and direct distance evaluations at witness points.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from cagegrasp.design.conditions import condition_21, condition_25_threshold
from cagegrasp.design.hand import load_design
from cagegrasp.design.planar import DiscSystem, equilateral
from cagegrasp.exceptions import CagegraspError, CollisionError, InvalidParameterError
from cagegrasp.kinematics.exact import (
    ExactResult,
    Primitive,
    conservatism,
    cylinder,
    exact_grasp_range,
    exact_grasp_range_2d,
    hand_bodies,
    hand_problem,
    palm_plate,
)
from cagegrasp.kinematics.exact.distance import BodySet
from cagegrasp.kinematics.quantities import check_pose, pose_quantities

SQRT3 = math.sqrt(3.0)


@pytest.fixture(scope="module")
def maeda():
    return load_design("maeda2012")


@pytest.fixture(scope="module")
def maeda_exact(maeda):
    return exact_grasp_range(maeda, 0.0, 30.0, tolerance=0.25)


# ----------------------------------------------------------------- distance fields
def _rotation(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def test_box_and_cylinder_signed_distances_match_projection():
    """Exact SDFs against the closest point by clipping local coordinates (1e-9 mm)."""
    rng = np.random.default_rng(3)
    for _ in range(100):
        R, c, half = _rotation(rng), rng.normal(size=3) * 5, rng.uniform(0.5, 4.0, 3)
        pts = rng.normal(size=(40, 3)) * 6
        u = (pts - c) @ R
        coords = [pts[:, 0], pts[:, 1], pts[:, 2]]
        inside = np.all(np.abs(u) <= half, axis=1)
        ref = np.where(inside, -np.min(half - np.abs(u), axis=1),
                       np.linalg.norm(u - np.clip(u, -half, half), axis=1))
        got = Primitive("box", c, R, half).signed_distance(coords, np.float64)
        np.testing.assert_allclose(got, ref, atol=1e-9)
        rho, hl = half[0], half[2]
        r, s = np.hypot(u[:, 0], u[:, 1]), u[:, 2]
        inside = (r <= rho) & (np.abs(s) <= hl)
        ref = np.where(inside, -np.minimum(rho - r, hl - np.abs(s)),
                       np.hypot(r - np.minimum(r, rho), s - np.clip(s, -hl, hl)))
        got = Primitive("cylinder", c, R, np.array([rho, rho, hl])).signed_distance(coords, np.float64)
        np.testing.assert_allclose(got, ref, atol=1e-9)


def test_culling_distances_are_the_closest_point_distances():
    """BodySet.distances_at_many (the culling test) against the closest point by clipping (1e-9 mm).

    Random boxes and cylinders in one set, at points inside and outside; every
    member's column is also the primitive's own float64 signed distance.
    """
    rng = np.random.default_rng(5)
    prims, refs = [], []
    pts = rng.normal(size=(300, 3)) * 6
    for i in range(12):
        R, c, half = _rotation(rng), rng.normal(size=3) * 5, rng.uniform(0.5, 4.0, 3)
        u = (pts - c) @ R
        if i % 2 == 0:
            inside = np.all(np.abs(u) <= half, axis=1)
            refs.append(np.where(inside, -np.min(half - np.abs(u), axis=1),
                                 np.linalg.norm(u - np.clip(u, -half, half), axis=1)))
            prims.append(Primitive("box", c, R, half))
        else:
            rho, hl = half[0], half[2]
            r, s = np.hypot(u[:, 0], u[:, 1]), u[:, 2]
            inside = (r <= rho) & (np.abs(s) <= hl)
            refs.append(np.where(inside, -np.minimum(rho - r, hl - np.abs(s)),
                                 np.hypot(r - np.minimum(r, rho), s - np.clip(s, -hl, hl))))
            prims.append(Primitive("cylinder", c, R, np.array([rho, rho, hl])))
    got = BodySet(tuple(prims)).distances_at_many(pts)
    assert got.shape == (len(pts), len(prims))
    np.testing.assert_allclose(got, np.stack(refs, axis=1), atol=1e-9)
    coords = [pts[:, 0], pts[:, 1], pts[:, 2]]
    for j, prim in enumerate(prims):
        np.testing.assert_allclose(got[:, j], prim.signed_distance(coords, np.float64), atol=1e-9)
    np.testing.assert_allclose(BodySet(tuple(prims)).distances_at(pts[7]), got[7], atol=0)


def test_palm_and_cylinder_constructors():
    palm = palm_plate(100.0, 10.0)
    pts = np.array([[0.0, 0.0, 7.0], [103.0, 0.0, 4.0], [50.0, 0.0, -5.0], [0.0, 0.0, -13.0]])
    got = palm.signed_distance([pts[:, 0], pts[:, 1], pts[:, 2]], np.float64)
    np.testing.assert_allclose(got, [7.0, 5.0, -5.0, 3.0], atol=1e-12)
    c = cylinder([1.0, 2.0, 3.0], [0.0, 2.0, 0.0], 2.0, 5.0)
    p = np.array([[1.0, 2.0 + 8.0, 3.0 + 6.0]])  # 3 beyond the cap, 4 beyond the side
    assert c.signed_distance([p[:, 0], p[:, 1], p[:, 2]], np.float64)[0] == pytest.approx(5.0)


def test_hand_bodies_agree_with_closed_form_axis_values(maeda):
    """On the hand axis, the 3-D fields give the flexion-plane figures of section 3/7.

    maeda2012 at (0, 30): the fit sphere on the axis is R_fit = 49.346 mm (table of
    docs/geometry.md section 7) and the soft room along the vertical links is
    D/sqrt(3) - a = 72.746 - 45 = 27.746 mm.
    """
    q = pose_quantities(maeda, 0.0, 30.0)
    bodies = hand_bodies(maeda, 0.0, 30.0)
    z = np.linspace(0.0, q.h_open, 20001)
    pts = np.stack([0 * z, 0 * z, z], axis=1)
    assert bodies.effective.at_points(pts).max() == pytest.approx(49.346, abs=1e-3)
    assert bodies.soft.at_points(pts).max() == pytest.approx(72.746 - 45.0, abs=1e-3)
    # the tip saddle on the axis: distance to the fingertip corners is d_tip / sqrt(3)
    f_open = bodies.rigid.at_points(np.array([[0.0, 0.0, q.h_open]]))[0]
    assert f_open == pytest.approx(q.d_tip / SQRT3, abs=1e-6)
    # float32 grid evaluation with culling equals the float64 point evaluation
    axes = [np.linspace(-95, 0, 30), np.linspace(0, 80, 25), np.linspace(-2, 125, 40)]
    grid = bodies.soft.evaluate(axes)
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    ref = bodies.soft.at_points(np.stack([X.ravel(), Y.ravel(), Z.ravel()], 1)).reshape(grid.shape)
    assert np.abs(grid - ref).max() < 1e-3


def test_soft_radius_comes_from_the_foam_argument(maeda):
    """The collision model carries the nominal foam; the bodies use the requested one."""
    b = hand_bodies(maeda, 0.0, 30.0, foam=10.0, max_strain=0.5)
    assert b.r_soft == pytest.approx(18.0 + 10.0)
    assert b.r_eff == pytest.approx(18.0 + 5.0)
    assert {p.half[0] for p in b.soft.primitives if p.role == "soft"} == {28.0}


# ----------------------------------------------------------------- 2-D
def test_section_IIIB_exact_range():
    """Section III-B: r_rigid 168, r_soft 198, d = 600 equilateral (mm).

    Worked by hand. The field is f(x) = min_i |x - c_i| - 168; centres at the
    vertices of an equilateral triangle of side d = 600, circumradius
    rho = d / sqrt(3) = 346.410.
    * Escape: a disc leaves between two robots along the bisector of their
      centres; on that line f is smallest at the midpoint, f = d/2 - 168 = 132
      (the grown discs of radius R + 168 just touch when R = 132): E = 132, (16).
    * Fit: the point farthest from all three centres inside the triangle is the
      circumcentre, f = rho - 168 = 178.410: F = 178.41 (Sum theta = pi in (17)).
    * Soft: the same with r_soft = 198: the soft pocket's top is
      rho - 198 = 148.410 and its escape d/2 - 198 = 102 lies below it, so it is a
      real pocket; (7) holds for R > 148.410 ((19)).
    So lo = max(132, 148.41) = 148.41 and hi = 178.41: the range (148.4, 178.4].
    """
    res = exact_grasp_range_2d(equilateral(168.0, 198.0, 600.0), tolerance=0.1)
    rho = 600.0 / SQRT3
    assert res.bound <= 0.1
    assert res.escape == pytest.approx(600.0 / 2 - 168.0, abs=res.escape_bound)
    assert res.fit == pytest.approx(rho - 168.0, abs=res.fit_bound)
    assert res.soft_sup == pytest.approx(rho - 198.0, abs=res.soft_bound)
    lo, hi = res.grasp_range
    assert lo == pytest.approx(148.41, abs=res.bound + 0.005)
    assert hi == pytest.approx(178.41, abs=res.bound + 0.005)
    assert res.verdict(150.0) == "holds"
    assert res.verdict(140.0) == "fails" and res.verdict(180.0) == "fails"
    assert res.to_json(150.0)["verdict"] == "holds"


def test_no_foam_only_caging_holds():
    """r_soft = r_rigid (docs/geometry.md section 7): caged for (132, 178.4], never grasped."""
    res = exact_grasp_range_2d(equilateral(168.0, 168.0, 600.0), tolerance=0.2)
    assert res.rigid_range[0] == pytest.approx(132.0, abs=res.bound)
    assert res.grasp_range is None
    assert res.verdict(150.0) == "fails"


def _formation(rng, kind):
    r = rng.uniform(40.0, 200.0)
    foam = 0.0 if rng.random() < 0.1 else rng.uniform(1.0, 80.0)
    while True:
        gaps = rng.uniform(0.0, 1.6 * r, 3)
        if kind == "closed":  # one gap nearly closed
            gaps[rng.integers(3)] = rng.choice([1e-3, 0.05, 0.5])
        d = 2.0 * r + gaps
        a, b, c = sorted(d)
        if c >= a + b:
            continue
        obtuse = c * c > a * a + b * b
        if kind == "obtuse" and not obtuse:
            continue
        if kind == "acute" and obtuse:
            continue
        return DiscSystem(r, r + foam, *d)


def _disc_truth(s: DiscSystem):
    """Independent truth for three discs: (E, F, S) for acute formations, None otherwise."""
    a, b, c = sorted(s.distances)
    if c * c >= a * a + b * b:
        return None
    area = 0.25 * math.sqrt((a + b + c) * (-a + b + c) * (a - b + c) * (a + b - c))
    rho = a * b * c / (4.0 * area)
    return c / 2.0 - s.r_rigid, rho - s.r_rigid, rho - s.r_soft


def test_condition_21_is_exact_for_three_discs():
    """Every decided verdict agrees with (21); acute formations match the geometry.

    Seeded: acute formations, obtuse ones (Fig. 17d: no cage at all) and nearly
    closed gaps (1e-3 to 0.5 mm). Radii are drawn over the whole range and at the
    ends of the independent range +- 3 bounds.
    """
    rng = np.random.default_rng(2012)
    decided = {"holds": 0, "fails": 0}
    undecided = 0
    for i in range(45):
        s = _formation(rng, ("acute", "obtuse", "closed")[i % 3])
        res = exact_grasp_range_2d(s, tolerance=0.1)
        truth = _disc_truth(s)
        radii = list(rng.uniform(1.0, max(s.distances) / 2.0 - s.r_rigid + 60.0, 8))
        if truth is None:
            assert res.grasp_range is None
        else:
            E, F, S = truth
            assert res.escape == pytest.approx(E, abs=res.escape_bound)
            # a pocket counts where it is deeper at the anchor than the bound of E
            assert res.pocket or F - E <= 2 * res.escape_bound + 1e-6
            if res.pocket:
                assert res.fit == pytest.approx(F, abs=res.fit_bound)
                assert max(res.soft_sup, 0.0) == pytest.approx(max(S, 0.0), abs=res.soft_bound)
            lo = max(E, S)
            radii += [v for v in (lo - 3 * res.bound, lo + 3 * res.bound, F - 3 * res.bound,
                                  F + 3 * res.bound, 0.5 * (lo + F)) if v > 0]
        for R in radii:
            v = res.verdict(R)
            if v == "undecided":
                undecided += 1
                continue
            holds = condition_21(s.r_rigid, s.r_soft, R, *s.distances).holds
            assert (v == "holds") == holds, (s, R, v, res)
            decided[v] += 1
    assert decided["holds"] >= 20 and decided["fails"] >= 100
    assert undecided <= 0.05 * (undecided + sum(decided.values()))


def test_2d_bound_is_honest():
    """A fine result lies within the coarse bound (plus its own) of a coarse one."""
    s = DiscSystem(120.0, 150.0, 330.0, 300.0, 360.0)
    coarse = exact_grasp_range_2d(s, tolerance=1.0)
    fine = exact_grasp_range_2d(s, tolerance=0.05)
    assert fine.bound <= 0.05 < coarse.bound <= 1.0
    for name, bname in (("escape", "escape_bound"), ("fit", "fit_bound"), ("soft_sup", "soft_bound")):
        gap = abs(getattr(fine, name) - getattr(coarse, name))
        assert gap <= getattr(coarse, bname) + getattr(fine, bname), name


def test_2d_full_baseline_agrees():
    s = DiscSystem(120.0, 150.0, 330.0, 300.0, 360.0)
    fast = exact_grasp_range_2d(s, tolerance=1.0)
    full = exact_grasp_range_2d(s, tolerance=1.0, method="full")
    assert full.info["neck_boxes"] == 0
    for name, bname in (("escape", "escape_bound"), ("fit", "fit_bound")):
        assert abs(getattr(fast, name) - getattr(full, name)) <= getattr(fast, bname) + getattr(full, bname)


# ----------------------------------------------------------------- 3-D
def test_maeda2012_section_IVC_holds(maeda_exact):
    """The softball of 42.5 mm at q1 = 0, q2 = 30 deg (Fig. 14) is grasped, exactly.

    Independent anchors: the escape through the tip opening passes the axis point
    at h_open, where the distance is d_tip/sqrt(3) = 39.658 mm, so E >= 39.658;
    the fit sphere on the axis gives F >= R_fit = 49.346 mm.
    """
    res = maeda_exact
    assert res.bound <= 0.25
    assert res.verdict(42.5) == "holds"
    assert res.escape + res.escape_bound >= 68.689 / SQRT3 - 1e-3
    assert res.fit + res.fit_bound >= 49.346 - 1e-3
    assert res.soft_sup + res.soft_bound >= 27.746 - 1e-3
    lo, hi = res.grasp_range
    assert 39.0 < lo < 40.5 and 49.0 < hi < 50.5


def test_json_contract_and_verdicts(maeda_exact):
    out = maeda_exact.to_json(42.5)
    assert set(out) == {"rigid_range", "soft_sup", "grasp_range", "bound", "verdict"}
    assert out["verdict"] == "holds" and len(out["grasp_range"]) == 2
    assert maeda_exact.to_json()["verdict"] is None
    lo, hi = maeda_exact.grasp_range
    assert maeda_exact.verdict(lo + 2 * maeda_exact.bound, hi - 2 * maeda_exact.bound) == "holds"
    assert maeda_exact.verdict(lo) == "undecided"
    assert maeda_exact.verdict(30.0) == "fails" and maeda_exact.verdict(42.5, 60.0) == "fails"
    with pytest.raises(InvalidParameterError):
        maeda_exact.verdict(45.0, 44.0)
    with pytest.raises(InvalidParameterError):
        maeda_exact.verdict(-1.0)


def test_verdict_rules_on_a_synthetic_result():
    r = ExactResult((10.0, 20.0), 12.0, (12.0, 20.0), 0.5, 10.0, 0.2, 20.0, 0.5, 0.4, True)
    assert r.lo == 12.0 and r.lo_bound == 0.4
    assert r.verdict(12.5, 19.4) == "holds"
    assert r.verdict(12.3) == "undecided" and r.verdict(19.6) == "undecided"
    assert r.verdict(11.6) == "fails" and r.verdict(20.6) == "fails"
    none = ExactResult(None, None, None, 0.3, 30.0, 0.3, None, 0.0, 0.0, False)
    assert none.verdict(30.1) == "undecided" and none.verdict(31.0) == "fails"


def test_3d_bound_is_honest(maeda):
    coarse = exact_grasp_range(maeda, 0.0, 30.0, tolerance=1.0)
    fine = exact_grasp_range(maeda, 0.0, 30.0, tolerance=0.2)
    assert fine.bound <= 0.2 < coarse.bound <= 1.0
    for name, bname in (("escape", "escape_bound"), ("fit", "fit_bound"), ("soft_sup", "soft_bound")):
        gap = abs(getattr(fine, name) - getattr(coarse, name))
        assert gap <= getattr(coarse, bname) + getattr(fine, bname), name


def test_3d_full_baseline_agrees(maeda):
    fast = exact_grasp_range(maeda, 0.0, 30.0, tolerance=1.0)
    full = exact_grasp_range(maeda, 0.0, 30.0, tolerance=1.0, method="full")
    for name, bname in (("escape", "escape_bound"), ("fit", "fit_bound"), ("soft_sup", "soft_bound")):
        assert abs(getattr(fast, name) - getattr(full, name)) <= getattr(fast, bname) + getattr(full, bname)


def test_inputs_are_validated(maeda):
    with pytest.raises(InvalidParameterError):
        exact_grasp_range(maeda, 0.0, 30.0, tolerance=0.0)
    with pytest.raises(CagegraspError):
        exact_grasp_range(maeda, 0.0, 90.0)  # outside the q2 limits
    with pytest.raises(ValueError):
        exact_grasp_range(maeda, 0.0, 30.0, tolerance=1.0, method="fast")


def test_conservatism_at_the_paper_pose(maeda):
    """At (0, 30) (25) is limited by the tip opening, whose saddle lies on the axis: exact."""
    c = conservatism(maeda, 0.0, 30.0, tolerance=0.5)
    q = pose_quantities(maeda, 0.0, 30.0)
    assert c["condition_25"] == pytest.approx(condition_25_threshold(q.d_tip, q.L, q.D, q.a))
    assert c["condition_25"] == pytest.approx(39.658, abs=1e-3)
    assert abs(c["difference"]) <= c["bound"] + 1e-9
    assert c["difference"] == pytest.approx(c["condition_25"] - c["exact_lo"])


# ----------------------------------------------------------------- soundness of (25)
def _axis_witness(design, q1, q2, radius, exact):
    """An independent reason why the grasp fails although (25) holds, or None.

    A centre c on the hand axis with dist'(c) >= R (the ball touches no rigid or
    soft part) joined to the anchor along the axis through points with dist >= R
    (so c is in the cage pocket), while E + bound < R (the ball cannot leave):
    then C'_free_ICS(R) is not empty and (7) fails.
    """
    p = hand_problem(design, q1, q2)
    h_open = pose_quantities(design, q1, q2).h_open
    z = np.linspace(0.0, h_open, 8001)
    pts = np.stack([0 * z, 0 * z, z], axis=1)
    soft, rigid = p.soft.at_points(pts), p.rigid.at_points(pts)
    za = p.anchor[2]
    if exact.escape + exact.escape_bound >= radius:
        return None
    step = z[1] - z[0]  # 1-Lipschitz: between samples the distance drops at most step/2
    for i in np.flatnonzero(soft >= radius + step):
        lo, hi = sorted((z[i], za))
        between = (z >= lo) & (z <= hi)
        if rigid[between].min() >= radius + step:
            return float(z[i])
    return None


def _random_design(rng, base):
    s = lambda lo, hi: rng.uniform(lo, hi)  # noqa: E731
    return base.replace(
        name="random", finger_base_radius=base.finger_base_radius * s(0.9, 1.1),
        link_lengths=tuple(v * s(0.8, 1.2) for v in base.link_lengths),
        link_thickness=base.link_thickness * s(0.8, 1.2), link_width=base.link_width * s(0.8, 1.2),
        foam=float(np.clip(base.foam * s(0.5, 1.3), *base.foam_bounds)), max_strain=s(0.5, 1.0))


def test_condition_25_soundness_property(maeda):
    """Where all four margins are positive, the exact verdict is never 'fails' -- except
    by the documented soft-part mechanism (see the counterexample tests below).

    Seeded: random designs around maeda2012 and compact_gripper, random poses within
    the limits (collisions skipped), a radius between (25)'s threshold and R_fit.
    The rigid part (22), (23) and the fit margin must always be sound. The exact
    verdict and an independent witness of a soft-part failure (:func:`_axis_witness`)
    must agree both ways: a 'fails' comes with a witness, and where a witness exists
    the verdict is not 'holds'. 24 seeded cases: their verdicts are 'holds' and (case 14)
    'undecided', the same as the first 40 (a soft-part failure is rare here; the
    counterexample tests below pin it).
    """
    rng = np.random.default_rng(25)
    bases = [maeda, load_design("compact_gripper")]
    checked = 0
    while checked < 24:
        try:
            d = _random_design(rng, bases[checked % 2])
            q1, q2 = rng.uniform(*d.q1_limits), rng.uniform(*d.q2_limits)
            q = pose_quantities(d, q1, q2)
        except (CollisionError, InvalidParameterError):
            continue
        threshold = condition_25_threshold(q.d_tip, q.L, q.D, q.a)
        if not (q.applicable and threshold < q.R_fit):
            continue
        R = rng.uniform(threshold, q.R_fit)
        if not check_pose(d, q1, q2, radius=R, condition="paper").holds:   # (25) + fit
            continue
        checked += 1
        res = exact_grasp_range(d, q1, q2, tolerance=0.25)
        verdict, witness = res.verdict(R), _axis_witness(d, q1, q2, R, res)
        if witness is not None:
            assert verdict != "holds", ("soft failure missed", d, q1, q2, R, witness)
        if verdict == "fails":
            assert res.pocket and R > res.escape + res.escape_bound, ("rigid caging unsound", d, q1, q2, R)
            assert R <= res.fit + res.fit_bound, ("fit unsound", d, q1, q2, R)
            assert witness is not None, ("unexplained", d, q1, q2, R)
    assert checked == 24


COUNTEREXAMPLES = [  # found by seeded explorations like the property test (800 cases, 7 found)
    ("compact_gripper",
     dict(finger_base_radius=35.18788788895648, link_thickness=13.01691040330564,
          link_lengths=(18.508065105257987, 22.448972353461812, 28.339480979771373),
          link_width=12.246044604381328, foam=4.987863248303388, max_strain=0.7551516248693426),
     -2.7597556233630964, 50.97659671902995, 23.779932173627362),
    ("compact_gripper",
     dict(finger_base_radius=37.0396419474027, link_thickness=14.400117375564873,
          link_lengths=(19.071725428886033, 26.883648983487866, 19.826867620990477),
          link_width=13.436029675524933, foam=4.333928048916145, max_strain=0.6056992239160324),
     -3.285064052866195, 73.61874398822945, 23.5646929669152),
    ("maeda2012",
     dict(finger_base_radius=76.33526580321303, link_thickness=29.911117940805724,
          link_lengths=(37.532098951120204, 48.281006445921605, 41.018197761388926),
          link_width=41.05093618818866, foam=14.326706428041277, max_strain=0.6489603523245744),
     -1.8311471780433237, 38.13566655652037, 45.742969195727554),
]


@pytest.mark.parametrize("base, changes, q1, q2, radius", COUNTEREXAMPLES)
def test_condition_24_is_not_sufficient(base, changes, q1, q2, radius):
    """Finding: (25) holds with all four margins positive, yet the ball is not grasped.

    (24) is evaluated at h_star only (the height of the largest side gap, here high
    up, where the bent distal soft parts leave little room); lower in the cage the
    soft parts leave more room than the ball needs. The witness is independent of
    the exact checker's soft figure: a centre on the axis below h_star, clear of
    every rigid and soft body by R, joined to the anchor inside the cage pocket,
    which the ball cannot leave (E + bound < R).
    """
    d = load_design(base).replace(name="counterexample", **changes)
    check = check_pose(d, q1, q2, radius=radius, condition="paper")   # (25) + fit
    assert check.holds and min(check.margins[k] for k in ("tip", "side", "soft", "fit")) > 0
    res = exact_grasp_range(d, q1, q2, tolerance=0.25)
    assert res.verdict(radius) == "fails"
    z = _axis_witness(d, q1, q2, radius, res)
    assert z is not None and z < pose_quantities(d, q1, q2).h_star
    assert res.soft_sup - res.soft_bound > radius


def test_escape_value_is_the_reconstruction_at_the_node():
    """The anchor's escape value by bisection equals skimage's reconstruction (a second method)."""
    from cagegrasp.kinematics.exact.escape import escape_field, escape_value
    rng = np.random.default_rng(3)
    for trial in range(12):
        shape = (9, 8, 7) if trial % 2 else (13, 11)
        f = rng.normal(0.0, 1.0, shape).astype(np.float32)
        if trial % 3 == 0:  # ties
            f = np.round(f, 1)
        seeds = np.zeros(shape, bool)
        if trial != 5:  # trial 5: no seed at all (the lowest value everywhere)
            seeds[0] = True
        e = escape_field(f, seeds)
        for idx in [tuple(int(rng.integers(n)) for n in shape) for _ in range(6)]:
            assert escape_value(f, seeds, idx) == float(e[idx])
    # a smooth field with many more values than ESCAPE_BAND: bisection, then the band graph
    from scipy import ndimage as ndi

    from cagegrasp.kinematics.exact.escape import ESCAPE_BAND
    f = ndi.gaussian_filter(rng.normal(0.0, 1.0, (40, 36, 30)), 3.0).astype(np.float32)
    seeds = np.zeros(f.shape, bool)
    seeds[:, 0] = seeds[-1] = True
    e = escape_field(f, seeds)
    many = 0
    for idx in [tuple(int(rng.integers(n)) for n in f.shape) for _ in range(10)]:
        many += np.unique(f[f <= f[idx]]).size > 2 * ESCAPE_BAND
        assert escape_value(f, seeds, idx) == float(e[idx])
    assert many >= 3


def test_band_graph_answers_as_the_full_labelling():
    """The bisection's band graph gives the composite graph's connectivity at every level of its bracket."""
    from cagegrasp.kinematics.exact.composite import _Band
    # escape routes oblique to the grid (the formation turned 35 deg), spacing 8 mm
    comp, e, H = _disc_composite(gaps=(400.0, 330.0, 370.0), H=8.0)
    # the anchor lies in a box that holds no seed: every route leaves it by interface edges
    assert comp.anchor_box is not None and all(box["seed_flat"].size == 0 for box in comp.boxes)
    for side in ("lower", "upper"):
        w = comp.weights(side)
        lo, hi = comp.bottleneck(side, e - 2 * H, e + 2 * H, 1e-3)
        for width in (0.5, 5.0, 40.0):
            band = _Band(comp, w, lo - width, hi + width)
            levels = np.linspace(lo - width, hi + width, 41).tolist() + [lo, hi]
            bn = np.asarray(band.bottleneck(), w[0].dtype)  # connected at t iff t <= bn (as _Probe compares)
            assert [bool(np.greater_equal(bn, t)) for t in levels] == [comp.connected(w, t) for t in levels]
            assert np.greater_equal(bn, lo)


def test_interface_pairs_match_the_definition_in_exact_arithmetic():
    """Each fine node of an open face joins the nearest coarse nodes within (1 + 1/k)/2 (fractions)."""
    import itertools
    from fractions import Fraction

    from cagegrasp.kinematics.exact.grid import interface_pairs, open_faces
    for k, span, lo, cshape in [(1, (2, 3), (1, 0), (5, 4)), (2, (2, 2, 1), (1, 1, 0), (4, 4, 3)),
                                (3, (1, 2, 2), (0, 1, 1), (3, 4, 4)), (4, (3, 2), (1, 2), (5, 4))]:
        lo, span = np.array(lo), np.array(span)
        faces = open_faces(lo, lo + span, cshape)
        fine = tuple(int(n) for n in span * k + 1)
        want = set()
        for f in itertools.product(*[range(n) for n in fine]):
            if not any(f[ax] == (0 if side == 0 else fine[ax] - 1) for ax, side in faces):
                continue
            c = [Fraction(i, k) for i in f]
            near = [sorted({math.floor(x), math.ceil(x)}) for x in c]
            for v in itertools.product(*near):
                if all(abs(x - y) <= Fraction(k + 1, 2 * k) for x, y in zip(c, v)):
                    want.add((tuple(int(y) + int(o) for y, o in zip(v, lo)), f))
        ci, fi = interface_pairs(fine, k, lo, faces)
        got = {(tuple(int(x) for x in a), tuple(int(x) for x in b)) for a, b in zip(ci, fi)}
        assert got == want


def _disc_composite(gaps=(262.0, 231.0, 248.0), H=5.0):
    """A rotated, uneven disc formation (caging by default) with neck boxes, its e* and spacing."""
    from cagegrasp.kinematics.exact import DiscSet
    from cagegrasp.kinematics.exact.composite import Composite
    from cagegrasp.kinematics.exact.escape import escape_value, neck_boxes
    from cagegrasp.kinematics.exact.grid import Grid
    turn = math.radians(35.0)
    rot = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
    centres = DiscSystem(100.0, 130.0, *gaps).centres() @ rot.T
    rigid = DiscSet(centres, 100.0)
    lower, upper = centres.min(axis=0) - 100.0, centres.max(axis=0) + 100.0

    def seeds(grid, f):
        x, y = grid.axes()
        out = ((x < lower[0]) | (x > upper[0]))[:, None] | ((y < lower[1]) | (y > upper[1]))[None, :]
        return np.broadcast_to(out, f.shape)

    coarse = Grid.aligned(centres.mean(axis=0), lower - 2 * H, upper + 2 * H, H)
    f_c = rigid.evaluate(coarse.axes())
    seeds_c = seeds(coarse, f_c)
    a = tuple(int(i) for i in np.rint((centres.mean(axis=0) - coarse.origin) / H))
    e = escape_value(f_c, seeds_c, a)
    boxes = [(lo, hi, 3) for lo, hi, _ in neck_boxes(f_c, seeds_c, a, e - 2 * H, e + H, margin=1)]
    return Composite(coarse, f_c, seeds_c, boxes, rigid.evaluate, seeds, a, 2e-3), e, H


def _plain_bisection(comp, w, lo, hi, eps):
    """The bracket by the textbook bisection, every level labelled (Composite.connected)."""
    from cagegrasp.tolerances import ANCHOR_ABOVE
    hi = min(hi, comp.anchor_weight(w) + ANCHOR_ABOVE)
    lo = min(lo, hi - eps)
    step = max(hi - lo, eps)
    while not comp.connected(w, lo):
        hi, lo = lo, lo - step
        step *= 2.0
    while hi - lo > eps:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if comp.connected(w, mid) else (lo, mid)
    return lo, hi


def test_bisection_with_guesses_gives_the_plain_bisections_bracket():
    """Whatever the guess (right, off either way, no spread), the bracket is the plain bisection's."""
    comp, e, H = _disc_composite()
    wa = float(comp.f_c[comp.anchor])
    for side in ("lower", "upper"):
        w = comp.weights(side)
        want = _plain_bisection(comp, w, e - 2 * H, e + 2 * H, 1e-3)
        bn = 0.5 * (want[0] + want[1])
        assert bn < wa - 2.0  # a pocket: the bracket's upper end is found, not the anchor's weight
        for guess in (None, (bn, 0.05), (bn, 0.0), (bn + 3.0, 0.1), (bn - 3.0, 0.1), (bn + 40.0, 1.0),
                      (bn - 25.0, 0.5)):
            assert comp.bottleneck(side, e - 2 * H, e + 2 * H, 1e-3, w, guess=guess) == want, guess
        for eps in (0.013, 0.4):
            for lo, hi in ((e - 7.3, e + 1.9), (e - 0.9, e + 11.0)):
                assert comp.bottleneck(side, lo, hi, eps, w, guess=(bn, 0.05)) == \
                    _plain_bisection(comp, w, lo, hi, eps)
        # a bracket that starts above the anchor's own weight, or one that must move down
        assert comp.bottleneck(side, e + 50.0, e + 60.0, 1e-3, w, guess=(bn, 0.05)) == \
            _plain_bisection(comp, w, e + 50.0, e + 60.0, 1e-3)
        assert comp.bottleneck(side, e + H, e + 2 * H, 1e-3, w, guess=(bn, 0.05)) == \
            _plain_bisection(comp, w, e + H, e + 2 * H, 1e-3)


def test_band_graph_components_are_the_labellings():
    """_Band.component and Composite.component read from a bisection's band give the labelled masks."""
    from cagegrasp.kinematics.exact.composite import _Band
    for (comp, e, H), side in itertools.product([_disc_composite(), _disc_composite((400.0, 330.0, 370.0), 8.0)],
                                                ("lower", "upper")):
        w = comp.weights(side)
        copy = (w[0].copy(), [x.copy() for x in w[1]])  # another object: component() labels it
        lo, hi = comp.bottleneck(side, e - 2 * H, e + 2 * H, 1e-3, w, guess=(e, 0.5))
        band = _Band(comp, w, lo - 6.0, hi + 6.0)
        for t in np.linspace(lo - 6.0, hi + 6.0, 13).tolist() + [lo, hi]:
            want_c, want_f = comp.component(copy, t)
            got_c, got_f = band.component(t)
            assert np.array_equal(got_c, want_c) and all(np.array_equal(a, b) for a, b in zip(got_f, want_f))
        assert want_c.any() or any(m.any() for m in want_f)
        comp.bottleneck(side, e - 2 * H, e + 2 * H, 1e-3, w, guess=(0.5 * (lo + hi), 0.05))
        assert comp.bisected(side) is w and comp.last_probe.band is not None
        got_c, got_f = comp.component(w, hi)  # from the probe's band
        want_c, want_f = comp.component(copy, hi)
        assert np.array_equal(got_c, want_c) and all(np.array_equal(a, b) for a, b in zip(got_f, want_f))
        assert comp.last_probe is None  # released
        if side == "upper":  # the certain part: {w- > t} labelled within the zone {w+ >= t}
            lower = comp.weights("lower")
            found = 0
            for t in (lo - 12.0, lo - 6.0, lo - 3.0, lo - 0.5, lo):
                zone = comp.component(copy, t)
                want_c, want_f = comp.component(lower, t, strict=True)
                got_c, got_f = comp.component(lower, t, strict=True, within=zone)
                assert np.array_equal(got_c, want_c) and all(np.array_equal(a, b) for a, b in zip(got_f, want_f))
                found += bool(want_c.any() or any(m.any() for m in want_f))
            assert found >= 2


def test_tiled_field_is_the_pointwise_field(maeda):
    """BodySet.evaluate (tiles and blocks, both dtypes) equals at_points' unculled minimum, node by node."""
    from cagegrasp.kinematics.exact.distance import TILED_MIN
    bodies = hand_bodies(maeda, 5.0, 40.0, 12.0)
    rng = np.random.default_rng(7)
    for shape, h in (((37, 29, 31), 1.3), ((53, 19, 23), 0.35), ((9, 11, 13), 2.0), ((1, 1, 300), 0.4)):
        origin = np.array([-60.0, 0.0, 10.0]) + rng.uniform(-3.0, 3.0, 3)
        axes = [o + h * np.arange(n) for o, n in zip(origin, shape)]
        pts = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
        assert (math.prod(shape) >= TILED_MIN) == (shape[0] > 30)
        for body in (bodies.rigid, bodies.soft):
            for dtype in (np.float32, np.float64):
                got = body.evaluate(axes, dtype)
                want = body.at_points(pts, dtype)
                assert got.dtype == dtype and np.array_equal(got, want.reshape(shape))
                if dtype == np.float64:  # the argmax of the culled runs (argmax_points) is the unculled one
                    order = rng.permutation(len(pts)) if shape[0] < 30 else np.arange(len(pts))
                    assert body.argmax_points(pts[order]) == int(np.argmax(want[order]))


def test_max_at_nodes_is_the_maximum_of_the_nodes(maeda):
    """max_at_nodes equals at_nodes' max and first argmax whenever the maximum is above the floor."""
    from cagegrasp.kinematics.exact import DiscSet
    body = hand_bodies(maeda, 0.0, 45.0, 20.0).soft
    rng = np.random.default_rng(11)
    axes = [-50.0 + 0.4 * np.arange(61), 0.4 * np.arange(27), 20.0 + 0.4 * np.arange(45)]
    shape = tuple(len(a) for a in axes)
    discs = DiscSet(np.array([[0.0, 0.0], [30.0, 5.0]]), 4.0)
    axes2 = [np.linspace(-20, 40, 50), np.linspace(-15, 25, 40)]
    for trial in range(8):
        mask = rng.random(shape) < (0.02 if trial % 2 else 0.6)
        if trial == 3:  # a tie: the same value at two masked nodes
            mask[:] = False
            mask[10, 0, 5] = mask[10, 0, 30] = True
        vals = body.at_nodes(axes, mask)
        top = float(vals.max())
        first = tuple(int(i[int(np.argmax(vals))]) for i in np.nonzero(mask))
        for floor in (-math.inf, top - 1.0, top - 1e-9):
            assert body.max_at_nodes(axes, mask, floor) == (top, first)
        m, _ = body.max_at_nodes(axes, mask, top + 0.5)
        assert m <= top + 0.5
        mask2 = rng.random((50, 40)) < 0.3
        v2 = discs.at_nodes(axes2, mask2)
        j = int(np.argmax(v2))
        assert discs.max_at_nodes(axes2, mask2) == (float(v2[j]), tuple(int(i[j]) for i in np.nonzero(mask2)))


def test_grid_helpers_match_numpy():
    """unique is np.unique; bounding_box is the extent of np.nonzero (grown, clipped)."""
    from cagegrasp.kinematics.exact.grid import bounding_box, unique
    rng = np.random.default_rng(5)
    for x in (rng.integers(0, 50, 1000), rng.integers(-2**40, 2**40, 5000), np.round(rng.normal(size=999), 2)
              .astype(np.float32), np.zeros(0, np.int64), np.array([3])):
        got, want = unique(x), np.unique(x)
        assert got.dtype == want.dtype and np.array_equal(got, want)
    for shape in ((7, 9, 4), (12, 5)):
        for _ in range(5):
            mask = rng.random(shape) < 0.03
            if not mask.any():
                mask[tuple(int(n) // 2 for n in shape)] = True
            idx = np.nonzero(mask)
            for grow in (0, 1, 2):
                want = tuple(slice(max(int(i.min()) - grow, 0), int(i.max()) + 1 + grow) for i in idx)
                assert bounding_box(mask, grow) == want


def test_neck_boxes_do_not_depend_on_the_grid_around_the_band():
    """Neck boxes of a field are those of the same field inside a wider grid, shifted (the crop)."""
    from cagegrasp.kinematics.exact.escape import escape_value, neck_boxes
    comp, e, H = _disc_composite()
    f, seeds, a = comp.f_c, comp.seeds_c, comp.anchor
    pad = ((3, 5), (4, 2))
    fp = np.pad(f, pad, constant_values=-1.0)  # below the band: never a route
    sp = np.pad(seeds, pad, constant_values=True)
    ap = tuple(i + p[0] for i, p in zip(a, pad))
    assert escape_value(fp, sp, ap) == e
    for t_lo, t_hi, margin in ((e - 2 * H, e + H, 1), (e - 3 * H, e + 0.5 * H, 2)):
        want = neck_boxes(f, seeds, a, t_lo, t_hi, margin=margin)
        got = neck_boxes(fp, sp, ap, t_lo, t_hi, margin=margin)
        assert want and len(got) == len(want)
        for (lo, hi, s), (lo2, hi2, s2) in zip(want, got):
            shift = np.array([p[0] for p in pad])
            assert s == s2 and np.array_equal(lo + shift, lo2) and np.array_equal(hi + shift, hi2)


def test_flat_interface_pairs_are_the_pairs():
    """interface_flat gives interface_pairs' pairs, in order, as flat indices, and their coarse positions."""
    from cagegrasp.kinematics.exact.grid import interface_flat, interface_pairs, open_faces
    rng = np.random.default_rng(9)
    for _ in range(40):
        d = int(rng.integers(2, 4))
        cshape = tuple(int(n) for n in rng.integers(3, 9, d))
        lo = np.array([int(rng.integers(0, n - 1)) for n in cshape])
        hi = np.array([int(rng.integers(a + 1, n)) for a, n in zip(lo, cshape)])
        k = int(rng.integers(1, 6))
        fine = tuple(int(n) for n in (hi - lo) * k + 1)
        faces = open_faces(lo, hi, cshape)
        ci, fi = interface_pairs(fine, k, lo, faces)
        c, f, at = interface_flat(fine, k, lo, faces, cshape)
        assert np.array_equal(c, np.ravel_multi_index(ci.T, cshape)) if ci.size else c.size == 0
        assert np.array_equal(f, np.ravel_multi_index(fi.T, fine)) if fi.size else f.size == 0
        assert np.array_equal(at, np.all(fi % k == 0, axis=1))
