"""The paper's quantities from Pinocchio kinematics (docs/geometry.md section 3).

Three kinds of reference: cases worked by hand with the planar chain of
section 1 (written out below, independent of the code's candidate-height
construction), the worked table of docs/geometry.md section 7 (an independent
implementation), and, for the collision boundary, a root of the hand formula.
"""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from cagegrasp.design.hand import load_design
from cagegrasp.exceptions import CollisionError, InvalidParameterError, PoseOutOfLimitsError
from cagegrasp.kinematics.hand_model import hand_model
from cagegrasp.kinematics.quantities import batch_quantities, check_pose, pose_opening, pose_quantities
from cagegrasp.optimize.evaluate import fast_quantities

S3 = math.sqrt(3.0)
RAD = math.pi / 180


@pytest.fixture(scope="module")
def maeda():
    return load_design("maeda2012")


@pytest.fixture(scope="module")
def maeda_exact():
    """maeda2012 with rho0 = 126/sqrt(3) exactly, as the section 7 table was computed."""
    return load_design("maeda2012").replace(finger_base_radius=126 / S3)


def chain(d, q1, q2):
    """Joint positions of the planar chain (section 1): J1, J2, T in (r, z), mm."""
    rho0 = d.finger_base_radius
    l0, l1, l2 = d.link_lengths
    b1, b2 = q1 * RAD, (q1 + q2) * RAD
    J1 = np.array([rho0, l0])
    J2 = J1 + l1 * np.array([-math.sin(b1), math.cos(b1)])
    T = J2 + l2 * np.array([-math.sin(b2), math.cos(b2)])
    return J1, J2, T


# docs/geometry.md section 7: q1, q2, d_tip, h_open, L, (h_star lo, hi), D, a, R_fit, min gap
TABLE = [
    (0, 30, 68.689, 106.311, 76.823, (0.0, 80.177), 126.000, 45.000, 49.346, 50.689),
    (20, 20, 36.492, 97.528, 76.823, (0.0, 36.826), 126.000, 45.000, 43.695, 18.492),
    (10, 0, 71.235, 115.659, 76.823, (0.0, 38.425), 126.000, 45.000, 47.022, 53.236),
    (-10, 20, 98.304, 115.659, 89.877, (84.316, 84.316), 139.535, 45.694, 55.936, 76.823),
    (-15, 40, 92.297, 107.580, 95.121, (81.797, 81.797), 147.521, 49.652, 56.206, 74.297),
]


def test_docs_table_is_the_tested_table():
    """docs/geometry.md section 7 states the same numbers this module tests."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "geometry.md").read_text()
    rows = []
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 10 and cells[0].lstrip("-").isdigit():
            hs = cells[5].split(" to ")
            rows.append(tuple(float(c) for c in cells[:5]) + ((float(hs[0]), float(hs[-1])),)
                        + tuple(float(c) for c in cells[6:]))
    assert rows == [tuple(float(x) if not isinstance(x, tuple) else x for x in r) for r in TABLE]


@pytest.mark.parametrize("row", TABLE, ids=[f"q1={r[0]},q2={r[1]}" for r in TABLE])
def test_worked_table_of_section_7(maeda_exact, row):
    q1, q2, d_tip, h_open, L, (hs_lo, hs_hi), D, a, R_fit, min_gap = row
    q = pose_quantities(maeda_exact, q1, q2)
    tol = 1e-3 + 5e-4  # the table's 1e-3 plus its rounding to three decimals
    assert q.d_tip == pytest.approx(d_tip, abs=tol)
    assert q.h_open == pytest.approx(h_open, abs=tol)
    assert q.L == pytest.approx(L, abs=tol)
    assert hs_lo - tol <= q.h_star <= hs_hi + tol
    assert q.D == pytest.approx(D, abs=tol)
    assert q.a == pytest.approx(a, abs=tol)
    assert q.R_fit == pytest.approx(R_fit, abs=tol)
    assert q.min_gap == pytest.approx(min_gap, abs=tol)


def test_min_gap_at_20_20_is_the_tip_corner(maeda_exact):
    """At q1 = q2 = 20 the smallest gap is at the fingertip corner nearest the axis
    (docs/geometry.md section 7): min gap = sqrt(3) r_tip - width/2 = d_tip - width/2
    = 36.492 - 18 = 18.492 mm, with r_tip worked by hand from the chain."""
    d = maeda_exact
    _, _, T = chain(d, 20, 20)
    b2 = 40 * RAD
    r_tip = T[0] - 18 * math.cos(b2)  # inner face corner at the tip
    q = pose_quantities(d, 20, 20)
    assert q.min_gap == pytest.approx(S3 * r_tip - 18, abs=1e-9)
    assert q.min_gap == pytest.approx(q.d_tip - d.link_width / 2, abs=1e-9)


def test_vertical_base_with_inward_flexion(maeda):
    """q1 = 0, q2 = 30: links 0 and 1 vertical, link 2 bent 30 deg inwards."""
    d = maeda
    rho0, h = d.finger_base_radius, d.half_thickness
    _, J2, T = chain(d, 0, 30)
    b2 = 30 * RAD
    tip_corner = T - h * np.array([math.cos(b2), math.sin(b2)])
    q = pose_quantities(d, 0, 30)
    assert q.d_tip == pytest.approx(S3 * tip_corner[0], abs=1e-9)
    assert q.h_open == pytest.approx(tip_corner[1], abs=1e-9)
    # the vertical links' inner faces are the widest section: L = sqrt3 (rho0 - t/2) - w/2
    assert q.L == pytest.approx(S3 * (rho0 - h) - d.link_width / 2, abs=1e-9)
    # soft section of a vertical link: a circle of radius t/2 + foam centred at rho0
    assert q.D == pytest.approx(S3 * rho0, abs=1e-9)
    assert q.a == pytest.approx(h + d.foam, abs=1e-9)
    # fit: the vertical effective bodies at rho0 - (t/2 + (1 - strain) foam)
    assert q.R_fit == pytest.approx(rho0 - d.effective_radius(), abs=1e-8)


def test_outward_flexion_moves_the_widest_section_to_the_joint(maeda):
    """q1 = -10, q2 = 20: link 1 leans outwards, so its inner face is widest at its top,
    joint 2, where link 2 (beta 10 deg) turns back in: L and h_star at J2's height."""
    d = maeda
    h = d.half_thickness
    _, J2, _ = chain(d, -10, 20)
    q = pose_quantities(d, -10, 20)
    r_in = J2[0] - h / math.cos(10 * RAD)  # both inner faces, 10 deg from vertical
    assert q.L == pytest.approx(S3 * r_in - d.link_width / 2, abs=1e-9)
    assert q.h_star == pytest.approx(J2[1], abs=1e-9)
    assert q.D == pytest.approx(S3 * J2[0], abs=1e-9)
    assert q.a == pytest.approx((h + d.foam) / math.cos(10 * RAD), abs=1e-9)


def test_outward_flexion_widest_at_the_tip_opening(maeda):
    """q1 = -15, q2 = 10: both links lean outwards (beta2 = -5 deg), so the gap grows
    up to the tip opening, at link 2's inner bottom corner, just above joint 2. At that
    height link 1's inner face (leaning out at 15 deg) is nearer the axis than the
    corner, so it sets r_in(h_open) and L."""
    d = maeda
    h = d.half_thickness
    _, J2, _ = chain(d, -15, 10)
    b1, b2 = -15 * RAD, -5 * RAD
    corner = J2 - h * np.array([math.cos(b2), math.sin(b2)])
    face = J2 - h * np.array([math.cos(b1), math.sin(b1)])  # link 1's inner top corner
    u1 = np.array([-math.sin(b1), math.cos(b1)])
    face_r = face[0] + (corner[1] - face[1]) * u1[0] / u1[1]  # inner face at h_open
    assert face_r < corner[0]
    q = pose_quantities(d, -15, 10)
    assert q.h_open == pytest.approx(corner[1], abs=1e-9)
    assert q.d_tip == pytest.approx(S3 * corner[0], abs=1e-9)
    assert q.L == pytest.approx(S3 * face_r - d.link_width / 2, abs=1e-9)


def r_tip_formula(d, q1, q2):
    _, _, T = chain(d, q1, q2)
    b2 = (q1 + q2) * RAD
    return T[0] - d.half_thickness * math.cos(b2)


def test_pose_just_short_of_collision(maeda):
    """At q1 = 35 deg the fingertips' inner corners meet between the fingers where
    sqrt3 r_tip = width/2: q2 from a root of the hand formula."""
    d = maeda
    q2c = brentq(lambda q2: S3 * r_tip_formula(d, 35, q2) - d.link_width / 2, 0, 30)
    assert 5.5 < q2c < 6.5
    q = pose_quantities(d, 35, q2c - 0.01)
    expected = S3 * r_tip_formula(d, 35, q2c - 0.01) - d.link_width / 2
    assert 0 < q.min_gap == pytest.approx(expected, abs=1e-9)
    with pytest.raises(CollisionError, match="adjacent fingers"):
        pose_quantities(d, 35, q2c + 0.01)


def test_other_fingers_are_rotated_copies(maeda):
    """Pinocchio's placements of fingers 1 and 2 are finger 0's, rotated by 120, 240 deg."""
    hm = hand_model(maeda)
    import pinocchio as pin

    hm.model  # noqa: B018
    data = hm.model.createData()
    pin.forwardKinematics(hm.model, data, hm.configuration(0.3, 0.5))
    for k in (1, 2):
        Rz = pin.utils.rotate("z", 2 * math.pi * k / 3)
        for link in ("q1", "q2"):
            a = data.oMi[hm.model.getJointId(f"f0_{link}")]
            b = data.oMi[hm.model.getJointId(f"f{k}_{link}")]
            assert np.allclose(Rz @ a.translation, b.translation, atol=1e-12)
            assert np.allclose(Rz @ a.rotation, b.rotation, atol=1e-12)


def test_check_pose_margins_section_iv(maeda):
    res = check_pose(maeda, 0, 30, radius=42.5)
    q = res.quantities
    assert res.margins["tip"] == pytest.approx(42.5 - q.d_tip / S3, abs=1e-12)
    assert res.margins["side"] == pytest.approx(42.5 - q.L / 2, abs=1e-12)
    assert res.margins["soft"] == pytest.approx(42.5 - (q.D / S3 - q.a), abs=1e-12)
    assert res.margins["fit"] == pytest.approx(q.R_fit - 42.5, abs=1e-12)
    assert res.limiting == "tip" and res.holds and res.applicable


def test_not_applicable_outside_80_deg(maeda):
    res = check_pose(maeda, 25, 58, radius=30)  # beta2 = 83 deg
    assert not res.applicable and not res.holds
    assert "beta2" in res.quantities.reason


def test_domain_boundary_at_exactly_80_deg(maeda):
    """|beta| <= 80 deg includes the boundary (docs/geometry.md section 3): beta2 = 25 + 55
    = 80 exactly is applicable, 80.001 is not; the fast path flags the same."""
    assert 25.0 + 55.0 == 80.0  # exact in binary floating point
    on = check_pose(maeda, 25, 55, radius=30)
    assert on.applicable and on.quantities.reason == ""
    off = check_pose(maeda, 25, 55.001, radius=30)
    assert not off.applicable and not off.holds and "beta2 = q1 + q2 = 80.001 deg" in off.quantities.reason
    fast = fast_quantities(maeda, np.array([25.0, 25.0]), np.array([55.0, 55.001]), maeda.foam,
                           maeda.max_strain)
    assert fast.applicable.tolist() == [True, False]
    wide = maeda.replace(q1_limits=(-85.0, 60.0))
    assert pose_quantities(wide, -80, 0, foam=0.0).applicable  # beta1 = beta2 = -80 exactly
    assert not pose_quantities(wide, -80.5, 0, foam=0.0).applicable


def test_hand_worked_pose_with_negative_q2(maeda_exact):
    """q1 = 20, q2 = -10 (beta1 = 20, beta2 = 10 deg): joint 2 opens, link 2 still leans in.

    By hand, from the chain: the innermost point of link 2 is its inner tip corner
    T - t/2 n2, so r_tip = T_r - t/2 cos(beta2) and h_open = T_z - t/2 sin(beta2); both
    links lean inwards, so r_in falls with h above the base link and L is the base
    links' gap sqrt3 (rho0 - t/2) - w/2 at every h in [0, l0]; at h = 0 only the base
    link's soft part is cut (link 1's soft part starts at l0 - r_soft sin 20 > 0), so
    the largest room is there: D = sqrt3 rho0, a = r_soft. The smallest gap is at the
    tip corner: d_tip - w/2.
    """
    d = maeda_exact.replace(q2_limits=(-30.0, 60.0))
    ht, rs = d.half_thickness, d.half_thickness + d.foam
    _, _, T = chain(d, 20, -10)
    b2 = 10 * RAD
    r_tip, h_open = T[0] - ht * math.cos(b2), T[1] - ht * math.sin(b2)
    q = pose_quantities(d, 20, -10)
    assert q.d_tip == pytest.approx(S3 * r_tip, abs=1e-9)
    assert q.h_open == pytest.approx(h_open, abs=1e-9)
    assert q.L == pytest.approx(S3 * (d.finger_base_radius - ht) - d.link_width / 2, abs=1e-9)
    assert d.link_lengths[0] - rs * math.sin(20 * RAD) > 0
    assert q.D == pytest.approx(S3 * d.finger_base_radius, abs=1e-9)
    assert q.a == pytest.approx(rs, abs=1e-9)
    assert q.min_gap == pytest.approx(S3 * r_tip - d.link_width / 2, abs=1e-9)
    assert q.applicable


def test_fingertips_crossing_the_axis_is_a_collision(maeda):
    """q1 = 60, q2 = 0: the straight finger reaches over the axis. By hand:
    T_r = rho0 - (l1 + l2) sin 60 and the inner tip corner r_tip = T_r - t/2 cos 60 < 0."""
    d = maeda
    r_tip = d.finger_base_radius - 80 * math.sin(60 * RAD) - d.half_thickness * math.cos(60 * RAD)
    assert r_tip < 0
    b = batch_quantities(d, 60.0, 0.0)
    assert float(b.d_tip) == pytest.approx(S3 * r_tip, abs=1e-9)
    assert not bool(b.collision_free)
    with pytest.raises(CollisionError, match="fingertips reach or cross the hand axis"):
        pose_quantities(d, 60, 0)


def test_foam_through_the_palm_is_a_collision(maeda):
    """A short base link (20 mm) and thick foam (30 mm) at q1 = 30, q2 = 0: the bottom
    cap of link 1's soft cylinder reaches l0 - (t/2 + foam) sin 30 = 20 - 48/2 = -4 mm,
    below the palm plane, while the cuboid (20 - 18/2 = 11 mm) and the knuckle
    (20 - 18 = 2 mm) stay above it. The reference path, the fast path and
    pose_quantities agree; without the foam the pose is free."""
    d = maeda.replace(link_lengths=(20.0, 45.0, 35.0))
    low = 20.0 - (d.half_thickness + 30.0) * math.sin(30 * RAD)
    b = batch_quantities(d, 30.0, 0.0, 30.0)
    assert float(b.min_z) == pytest.approx(low, abs=1e-9) and low == pytest.approx(-4.0)
    assert not bool(b.collision_free)
    fast = fast_quantities(d, np.array([30.0]), np.array([0.0]), 30.0, d.max_strain)
    assert not fast.collision_free[0] and fast.min_z[0] == pytest.approx(low, abs=1e-9)
    with pytest.raises(CollisionError, match="foam passes through the palm"):
        pose_quantities(d, 30, 0, foam=30)
    q = pose_quantities(d, 30, 0, foam=0.0)  # the bare cuboids and knuckles are clear
    assert q.applicable
    # the palm check holds at the boundary: foam f with 20 = (18 + f) sin 30, f = 22
    assert bool(batch_quantities(d, 30.0, 0.0, 22.0 - 1e-6).collision_free)
    assert not bool(batch_quantities(d, 30.0, 0.0, 22.0 + 1e-6).collision_free)


def test_invalid_pose_inputs(maeda):
    with pytest.raises(PoseOutOfLimitsError, match="q1 = -30"):
        pose_quantities(maeda, -30, 0)
    with pytest.raises(PoseOutOfLimitsError, match="q2"):
        pose_quantities(maeda, 0, 61)
    with pytest.raises(InvalidParameterError, match="q2"):
        pose_quantities(maeda, 0, float("nan"))
    with pytest.raises(InvalidParameterError, match="foam"):
        pose_quantities(maeda, 0, 30, foam=50)
    with pytest.raises(InvalidParameterError, match="max_strain"):
        pose_quantities(maeda, 0, 30, max_strain=0)
    with pytest.raises(InvalidParameterError, match="r_min"):
        check_pose(maeda, 0, 30, r_min=45, r_max=40)


@pytest.mark.parametrize("row", TABLE[:3])
def test_pose_opening_is_the_opening_of_section_7(maeda_exact, row):
    """pose_opening's h_open is the section 7 table's (hand-computed, 1e-3 mm)."""
    q1, q2, _, h_open = row[:4]
    got = pose_opening(maeda_exact, q1, q2)
    assert got[:4] == (q1, q2, maeda_exact.foam, maeda_exact.max_strain)
    assert got[4] == pytest.approx(h_open, abs=1e-3)


def test_pose_opening_validates_as_pose_quantities(maeda):
    """The checks of pose_opening: the hand-derived collisions above, the input errors, and
    on random poses (some colliding) the same error or the same pose and h_open as pose_quantities."""
    with pytest.raises(CollisionError, match="fingertips reach or cross the hand axis"):
        pose_opening(maeda, 60, 0)
    short = maeda.replace(link_lengths=(20.0, 45.0, 35.0))
    with pytest.raises(CollisionError, match="foam passes through the palm"):
        pose_opening(short, 30, 0, foam=30)
    assert pose_opening(short, 30, 0, foam=0.0)[2] == 0.0
    for kwargs, err in (({"q1_deg": -30, "q2_deg": 0}, PoseOutOfLimitsError),
                        ({"q1_deg": 0, "q2_deg": float("nan")}, InvalidParameterError),
                        ({"q1_deg": 0, "q2_deg": 30, "foam": 50}, InvalidParameterError),
                        ({"q1_deg": 0, "q2_deg": 30, "max_strain": 0}, InvalidParameterError)):
        with pytest.raises(err):
            pose_opening(maeda, **kwargs)
    rng = np.random.default_rng(4)
    outcomes = set()
    for _ in range(40):
        q1, q2 = rng.uniform(*maeda.q1_limits), rng.uniform(*maeda.q2_limits)
        foam = rng.uniform(*maeda.foam_bounds)
        try:
            q = pose_quantities(maeda, q1, q2, foam)
        except CollisionError as e:
            with pytest.raises(CollisionError) as got:
                pose_opening(maeda, q1, q2, foam)
            assert str(got.value) == str(e)
            outcomes.add("collision")
            continue
        assert pose_opening(maeda, q1, q2, foam) == (q.q1, q.q2, q.foam, q.max_strain, q.h_open)
        outcomes.add("free")
    assert outcomes == {"collision", "free"}
