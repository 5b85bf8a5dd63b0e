"""The named pieces against the reference quantities, the NLP's bookkeeping, the planar closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cagegrasp.design.conditions import condition_21
from cagegrasp.design.hand import load_design
from cagegrasp.exceptions import InvalidParameterError
from cagegrasp.kinematics.quantities import batch_quantities
from cagegrasp.optimize.evaluate import fast_quantities
from cagegrasp.optimize.nlp import build_nlp
from cagegrasp.optimize.pieces import REGIONS, all_modes, numeric_parts
from cagegrasp.optimize.planar import optimize_planar, planar_margins

SQRT3 = math.sqrt(3.0)


@pytest.mark.parametrize("name", ["maeda2012", "compact_gripper"])
def test_fast_quantities_equal_reference(name):
    design = load_design(name)
    rng = np.random.default_rng(3)
    n = 400
    q1 = rng.uniform(*design.q1_limits, n)
    q2 = rng.uniform(*design.q2_limits, n)
    f = rng.uniform(*design.foam_bounds, n)
    q1[:20], q2[20:40], q2[40:50] = 0.0, 0.0, -q1[40:50]  # sign boundaries
    ref = batch_quantities(design, q1, q2, f)
    fast = fast_quantities(design, q1, q2, f, design.max_strain)
    ok = ref.applicable & ref.collision_free
    assert ok.sum() > 100
    assert np.array_equal(ref.applicable, fast.applicable)
    assert np.array_equal(ref.collision_free, fast.collision_free)
    for key in ("d_tip", "h_open", "L", "min_gap"):
        assert np.allclose(getattr(ref, key)[ok], getattr(fast, key)[ok], atol=1e-9), key
    room = lambda q: q.D / SQRT3 - q.a  # noqa: E731
    assert np.allclose(room(ref)[ok], room(fast)[ok], atol=1e-9)
    assert np.allclose(ref.R_fit[ok], fast.R_fit[ok], atol=1e-5)


@pytest.mark.parametrize("name, limits", [("maeda2012", (-80.0, 80.0, -80.0, 80.0)),
                                          ("compact_gripper", (-15.0, 70.0, -10.0, 75.0))])
def test_regions_hold_the_side_gap_of_every_sign_pattern(name, limits):
    """Each region's named points attain the reference's ``L`` (every candidate height,
    docs/geometry.md section 3) at every valid pose of a 2.5 deg grid, and the sign
    patterns of those poses are exactly the regions' keys (``q1, q2 < 0`` with
    ``q1 + q2 > 0`` cannot occur). maeda2012 over the whole domain; compact_gripper
    over its joint limits (at ``q1 <= -73`` deg, outside them, its named points
    overstate ``L`` by up to 3 mm: conservative, and never evaluated by the optimiser)."""
    design = load_design(name).replace(q1_limits=limits[:2], q2_limits=limits[2:])
    q1, q2 = (a.ravel() for a in np.meshgrid(
        np.unique(np.append(np.arange(limits[0], limits[1] + 0.1, 2.5), 0.0)),
        np.unique(np.append(np.arange(limits[2], limits[3] + 0.1, 2.5), 0.0))))
    q1, q2 = np.append(q1, [10.0, -25.0]), np.append(q2, [-10.0, 25.0])  # beta2 = 0 exactly
    ref = batch_quantities(design, q1, q2)
    ok = ref.applicable & ref.collision_free
    pts = numeric_parts(design, q1, q2).pts
    seen = set()
    for j in np.flatnonzero(ok):
        signs = ("+" if q1[j] >= 0 else "-", "+" if q2[j] >= 0 else "-",
                 "+" if q1[j] + q2[j] > 0 else "-")
        seen.add(signs)
        r = max(float(np.ravel(pts[p][0])[j]) for p in REGIONS[signs].side)
        assert SQRT3 * r - design.link_width / 2 == pytest.approx(ref.L[j], abs=1e-9), (q1[j], q2[j])
    assert seen == set(REGIONS)
    assert len(all_modes()) == len(set(all_modes()))


def test_nlp_built_once_per_design():
    design = load_design("maeda2012")
    assert build_nlp(design) is build_nlp(design)
    assert {"tip", "side", "soft", "fit"} == set(build_nlp(design).family)


def test_planar_closed_form_beats_brute_force():
    r, lo, hi, fb = 168.0, 140.0, 155.0, (0.0, 30.0)
    res = optimize_planar(r, r_min=lo, r_max=hi, foam_bounds=fb)
    ds = np.linspace(2 * r, 900.0, 20001)
    best = -np.inf
    for foam in np.linspace(*fb, 7):
        m = np.min(np.vstack(list(planar_margins(ds, r, foam, lo, hi).values())), axis=0)
        best = max(best, m.max())
    assert res.margin >= best - 1e-6
    assert res.feasible and res.status == "closed_form"
    for radius in (lo, hi):  # condition (21) holds at the optimum over the range
        assert condition_21(r, r + res.foam, radius, *(res.distance,) * 3).holds


def test_planar_paper_case_and_margin_meaning():
    # Section III-B: r_rigid 168, foam 30, R 150: the optimum distance holds condition (21)
    res = optimize_planar(168.0, radius=150.0, foam_bounds=(30.0, 30.0))
    assert res.feasible and res.foam == 30.0
    m = res.margin
    assert condition_21(168.0, 198.0, 150.0 - m + 1e-6, *(res.distance,) * 3).holds
    assert not condition_21(168.0, 198.0, 150.0 - m - 1e-3, *(res.distance,) * 3).holds


def test_planar_infeasible_and_bad_input():
    res = optimize_planar(168.0, r_min=100.0, r_max=200.0, foam_bounds=(0.0, 30.0))
    assert not res.feasible and "R_min above" in res.advice
    with pytest.raises(InvalidParameterError):
        optimize_planar(-1.0, radius=10.0)
    with pytest.raises(InvalidParameterError):
        optimize_planar(10.0, radius=10.0, foam_bounds=(5.0, 1.0))


@pytest.mark.parametrize("name", ["maeda2012", "compact_gripper"])
def test_peak_room_of_many_poses_is_each_pose_alone(name):
    """On many poses ``_peak_room`` evaluates a point only where it is tied
    (``PEAK_SUBSET``): the peak, its soft room and the bounding soft part of every pose
    must be those of the pose evaluated alone, bit for bit."""
    from cagegrasp.optimize.evaluate import PEAK_SUBSET

    d = load_design(name)
    rng = np.random.default_rng(8)
    n = PEAK_SUBSET + 36
    q1 = rng.uniform(*d.q1_limits, n)
    q2 = rng.uniform(*d.q2_limits, n)
    f = rng.uniform(*d.foam_bounds, n)
    many = fast_quantities(d, q1, q2, f, d.max_strain, fit=False)
    assert len(set(many.peak.tolist())) >= 2   # several points are peaks: subsets are taken
    for j in range(0, n, 5):
        one = fast_quantities(d, q1[j:j + 1], q2[j:j + 1], f[j:j + 1], d.max_strain, fit=False)
        for k in ("h_star", "D", "a", "soft"):
            assert getattr(one, k).tobytes() == getattr(many, k)[j:j + 1].tobytes(), (k, j)
        assert one.peak[0] == many.peak[j]


@pytest.mark.parametrize("name", ["maeda2012", "compact_gripper"])
def test_grid_modes_are_each_cells_own(name):
    """The grid builds each distinct mode once (``global_search._cell_modes``): every cell's
    mode must be ``mode_of`` of that cell (its region signs, peak and soft part), and its
    sound form the same without the soft part and with an empty chain."""
    from cagegrasp.optimize.global_search import grid_table, mode_of
    from cagegrasp.optimize.pieces import Mode, region_signs

    d = load_design(name)
    t = grid_table(d, d.max_strain)
    assert len(t.modes) == len(t.sound_modes) == t.q1.size
    for j in range(t.q1.size):
        m = t.modes[j]
        assert m == mode_of(t.fq, j)
        assert m.signs == region_signs(t.q1[j], t.q2[j])
        assert t.sound_modes[j] == Mode(m.signs, m.peak, None, ())
    assert len(set(t.modes)) > 3


def test_block_evaluation_equals_one_map():
    """``pieces._evaluate_blocks`` (a large batch through one map of ``MAP_BLOCK`` poses,
    the last block padded) against a map of the batch's own size, bit for bit, at sizes
    around the block; and the map's points against the Pinocchio model's (the named
    point ``T2top`` is link 2's inner top corner, to 1e-9 mm)."""
    from cagegrasp.kinematics.hand_model import hand_model
    from cagegrasp.kinematics.parametric import design_vector
    from cagegrasp.optimize.pieces import MAP_BLOCK, _evaluate_blocks, _evaluate_map, features_function
    from cagegrasp.units import deg_to_rad

    d = load_design("compact_gripper")
    fn, dv = features_function(d), design_vector(d)
    rng = np.random.default_rng(6)
    for n in (1, MAP_BLOCK - 1, MAP_BLOCK, MAP_BLOCK + 1, 2 * MAP_BLOCK + 45):
        q = np.vstack([rng.uniform(*d.q1_limits, n), rng.uniform(*d.q2_limits, n)])
        got = _evaluate_blocks(fn, deg_to_rad(q), dv)
        want = _evaluate_map(fn.map(n), deg_to_rad(q), dv)
        assert got.shape == want.shape and got.tobytes() == want.tobytes()
    q = np.vstack([rng.uniform(*d.q1_limits, 40), rng.uniform(*d.q2_limits, 40)])
    npp = numeric_parts(d, q[0], q[1])   # more than 16 poses: the blocks
    link2 = hand_model(d).parts(deg_to_rad(q[0]), deg_to_rad(q[1])).rigid[2]
    c = link2.corners()[1]   # (s, t) = (+, -): the inner face's top corner
    assert np.allclose(npp.pts["T2top"][0], c[0], atol=1e-9) and np.allclose(npp.pts["T2top"][1], c[1], atol=1e-9)


def test_unique_poses_equal_the_axis_form():
    """``pieces._unique_poses`` (pairs sorted as complex numbers) against
    ``np.unique(..., axis=1)``: grid-like repeated poses, zeros of both signs, NaN."""
    from cagegrasp.optimize.pieces import _unique_poses

    rng = np.random.default_rng(4)
    grid = np.meshgrid(np.linspace(-80.0, 80.0, 17), np.linspace(0.0, 90.0, 10), np.arange(5), indexing="ij")
    cases = [(grid[0].ravel(), grid[1].ravel()),
             (rng.choice([-5.0, 0.0, 5.0, 7.5], 300), rng.choice([0.0, 1.0, 2.0], 300)),
             (rng.choice([-0.0, 0.0, 5.0], 50), rng.choice([0.0, -0.0], 50)),
             (np.array([1.0, np.nan, 1.0, 2.0] * 5), np.array([3.0, 3.0, 3.0, np.nan] * 5))]
    for q1, q2 in cases:
        u, inv = _unique_poses(q1, q2)
        want_u, want_inv = np.unique(np.vstack([q1, q2]), axis=1, return_inverse=True)
        assert np.array_equal(u, want_u, equal_nan=True)
        assert np.array_equal(np.signbit(u), np.signbit(want_u))
        assert np.array_equal(inv.ravel(), want_inv.ravel())
