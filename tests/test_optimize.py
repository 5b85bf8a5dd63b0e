"""The design optimiser: global optimality against a grid, the reference
margins, infeasible answers, non-convergence, determinism, select_pose."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cagegrasp.design.conditions import CONDITIONS
from cagegrasp.design.hand import load_design
from cagegrasp.exceptions import InvalidParameterError, NotConvergedError
from cagegrasp.kinematics.quantities import batch_quantities, check_pose
from cagegrasp.optimize.optimizer import optimize as _optimize
from cagegrasp.optimize.select import TOL, prepare, select_pose, selector

SQRT3 = math.sqrt(3.0)
GRID_TOL = 0.01  # mm: the optimum may be below the grid optimum by at most this


def optimize(design, **kw):
    """The optimiser without certification; the paper's condition unless another is asked
    for (these tests pin today's optima of (25); the sound condition has its own file)."""
    kw.setdefault("condition", "paper")
    kw.setdefault("certify", False)
    return _optimize(design, **kw)


def grid_optimum(design, r_min, r_max, foam=None, condition="paper"):
    """Best design margin on a coarse reference grid refined around its best cell (mm)."""
    fb = (foam, foam) if foam is not None else design.foam_bounds

    def best_on(q1s, q2s, fs):
        Q1, Q2, F = (a.ravel() for a in np.meshgrid(q1s, q2s, fs, indexing="ij"))
        b = batch_quantities(design, Q1, Q2, F)
        soft = b.D / SQRT3 - b.a if condition == "paper" else b.S_axis
        m = np.min([r_min - b.d_tip / SQRT3, r_min - b.L / 2, r_min - soft,
                    b.R_fit - r_max], axis=0)
        m = np.where(b.applicable & b.collision_free, m, -np.inf)
        j = int(np.argmax(m))
        return m[j], Q1[j], Q2[j], F[j]

    q1lo, q1hi = max(design.q1_limits[0], -80), min(design.q1_limits[1], 80)
    q1s, q2s = np.linspace(q1lo, q1hi, 11), np.linspace(*design.q2_limits, 11)
    fs = np.linspace(*fb, 5) if fb[0] < fb[1] else np.array([fb[0]])
    m, a, b, c = best_on(q1s, q2s, fs)
    s1, s2, sf = q1s[1] - q1s[0], q2s[1] - q2s[0], (fs[1] - fs[0]) if fs.size > 1 else 0.0
    for _ in range(2):  # refine: a 9x9x9 grid over the neighbouring cells, twice
        fine_f = np.clip(np.linspace(c - sf, c + sf, 9), *fb) if sf else np.array([c])
        m2, a, b, c = best_on(np.clip(np.linspace(a - s1, a + s1, 9), q1lo, q1hi),
                              np.clip(np.linspace(b - s2, b + s2, 9), *design.q2_limits), fine_f)
        m = max(m, m2)
        s1, s2, sf = s1 / 4, s2 / 4, sf / 4
    return m


CASES = [("maeda2012", 40.0, 45.0), ("maeda2012", 50.0, 55.0), ("maeda2012", 60.0, 60.0),
         ("compact_gripper", 22.0, 26.0), ("compact_gripper", 20.0, 20.0)]


@pytest.mark.parametrize("condition", ["paper", "sound"])
@pytest.mark.parametrize("name,r_min,r_max", CASES)
def test_optimum_beats_grid_and_matches_check(name, r_min, r_max, condition):
    design = load_design(name)
    res = optimize(design, r_min=r_min, r_max=r_max, condition=condition)
    assert res.status == "optimal" and res.condition == condition
    assert res.margin >= grid_optimum(design, r_min, r_max, condition=condition) - GRID_TOL
    ref = check_pose(design, res.q1, res.q2, r_min=r_min, r_max=r_max, foam=res.foam,
                     condition=condition)
    for k in ("tip", "side", "soft", "soft_sound", "fit"):
        assert res.margins[k] == pytest.approx(ref.margins[k], abs=1e-9)
    assert res.margin == pytest.approx(ref.margin, abs=1e-9)
    assert res.limiting == ref.limiting or res.margins[res.limiting] == pytest.approx(ref.margin)
    assert res.feasible == ref.holds
    assert set(res.active) <= set(CONDITIONS[condition]) and res.limiting in res.active


def test_flat_optimum_tie_break_maximises_next_margin():
    """maeda2012 at 40-45 mm: side is capped at R_min - L_base/2 at every closing pose, so
    the tie-break must push the next-smallest margin well above the cap."""
    design = load_design("maeda2012")
    res = optimize(design, r_min=40.0, r_max=45.0)
    l_base = SQRT3 * (design.finger_base_radius - design.half_thickness) - design.link_width / 2
    assert res.margins["side"] == pytest.approx(40.0 - l_base / 2, abs=1e-6)
    others = sorted(v for k, v in res.margins.items() if k != "side")
    assert others[0] > res.margin + 3.0
    # no grid point with the capped side margin has a larger second-smallest margin
    q1, q2, f = np.meshgrid(np.linspace(0, 30, 16), np.linspace(0, 60, 31), np.linspace(0, 40, 9),
                            indexing="ij")
    b = batch_quantities(design, q1.ravel(), q2.ravel(), f.ravel())
    ms = np.vstack([40 - b.d_tip / SQRT3, 40 - b.L / 2, 40 - (b.D / SQRT3 - b.a), b.R_fit - 45])
    ok = b.applicable & b.collision_free & (np.abs(ms[1] - res.margin) < 1e-6)
    second = np.sort(ms, axis=0)[1]
    assert others[0] >= second[ok].max() - GRID_TOL


@pytest.mark.parametrize("name,r_min,r_max", [("maeda2012", 40.0, 45.0), ("compact_gripper", 20.0, 20.0),
                                              ("maeda2012", 42.5, 42.5)])
def test_capped_search_equals_full_search(name, r_min, r_max, monkeypatch):
    """Where a grid cell attains the side cap, the capped search (stage 1 skipped) must
    give the full search's design margin and a lexicographic key at least as good."""
    from cagegrasp.optimize import optimizer as opt_mod

    design = load_design(name)
    req = opt_mod.make_request(design, None, r_min, r_max, None, None, None)
    capped = opt_mod._capped_search(req, 150, [])
    assert capped is not None  # these cases take the capped path
    fast = optimize(design, r_min=r_min, r_max=r_max)
    monkeypatch.setattr(opt_mod, "_capped_search", lambda *a: None)
    full = optimize(design, r_min=r_min, r_max=r_max)
    assert fast.margin == pytest.approx(full.margin, abs=1e-6)
    key = lambda r: sorted(r.margins.values())  # noqa: E731
    for a, b in zip(key(fast), key(full)):  # lexicographically >= (to 1e-6 mm)
        if abs(a - b) > 1e-6:
            assert a > b
            break


def test_capped_tie_break_against_a_grid_of_the_whole_box():
    """compact_gripper at 20 mm (capped in two sign regions): no grid point at the cap
    has a larger second-smallest margin than the answer (2 deg / 7 foam levels over the
    box, then 0.25 deg / 0.25 mm around the best point)."""
    design = load_design("compact_gripper")
    res = optimize(design, radius=20.0)
    others = sorted(v for k, v in res.margins.items() if k != "side")

    def best_second(q1s, q2s, fs):
        q1, q2, f = (a.ravel() for a in np.meshgrid(q1s, q2s, fs, indexing="ij"))
        b = batch_quantities(design, q1, q2, f)
        ms = np.vstack([20 - b.d_tip / SQRT3, 20 - b.L / 2, 20 - (b.D / SQRT3 - b.a), b.R_fit - 20])
        ok = b.applicable & b.collision_free & (ms.min(axis=0) >= res.margin - 1e-6)
        second = np.where(ok, np.sort(ms, axis=0)[1], -np.inf)
        j = int(np.argmax(second))
        return second[j], q1[j], q2[j], f[j], int(ok.sum())

    lo, hi = design.q1_limits, design.q2_limits
    v, a, b, c, n = best_second(np.arange(lo[0], lo[1] + 1e-9, 2.0), np.arange(hi[0], hi[1] + 1e-9, 2.0),
                                np.linspace(*design.foam_bounds, 7))
    assert n > 10
    fine = lambda x, w, bounds: np.clip(np.linspace(x - w, x + w, 9), *bounds)  # noqa: E731
    v2, *_ = best_second(fine(a, 1.0, lo), fine(b, 1.0, hi), fine(c, 1.0, design.foam_bounds))
    assert others[0] >= max(v, v2) - GRID_TOL


@pytest.mark.parametrize("name,r_min,r_max", CASES)
def test_without_tie_break_same_design_margin(name, r_min, r_max):
    """``tie_break=False``: the same design margin (it only skips the refinement among
    optimal points), confirmed by the reference; no solve at all where a grid cell
    attains the side cap (compact_gripper at 20 mm, maeda2012 at 40-45 mm)."""
    design = load_design(name)
    full = optimize(design, r_min=r_min, r_max=r_max)
    quick = optimize(design, r_min=r_min, r_max=r_max, tie_break=False)
    assert quick.margin == pytest.approx(full.margin, abs=1e-6)
    assert quick.iterations <= full.iterations
    ref = check_pose(design, quick.q1, quick.q2, r_min=r_min, r_max=r_max, foam=quick.foam)
    for k in ("tip", "side", "soft", "fit"):
        assert quick.margins[k] == pytest.approx(ref.margins[k], abs=1e-9)
    if (name, r_min) in {("compact_gripper", 20.0), ("maeda2012", 40.0)}:
        assert quick.iterations == 0


@pytest.mark.parametrize("r_min,r_max", [(50.0, 55.0), (60.0, 60.0)])
def test_strict_vertex_skips_the_slack_stage(r_min, r_max, monkeypatch):
    """maeda2012 at 50-55 and 60 mm: three margins meet at a strict vertex. The second-
    order test skips the next stage; forcing it, the stage can only spend the slack:
    its answer is within SKIP_TOL of ours margin by margin, and ours is at least as good
    lexicographically at 1e-9 mm (its three smallest margins are lower)."""
    from cagegrasp.optimize import local

    design = load_design("maeda2012")
    ours = optimize(design, r_min=r_min, r_max=r_max)
    monkeypatch.setattr(local, "strict_optimum", lambda *a, **k: False)
    forced = optimize(design, r_min=r_min, r_max=r_max)
    assert forced.iterations > ours.iterations  # the stage ran only when forced
    a, b = sorted(ours.margins.values()), sorted(forced.margins.values())
    assert np.allclose(a, b, atol=local.SKIP_TOL)
    ka, kb = (tuple(round(v / 1e-9) for v in x) for x in (a, b))
    assert ka >= kb


def test_infeasible_range_limiting_and_advice():
    design = load_design("maeda2012")
    res = optimize(design, r_min=20.0, r_max=60.0)
    assert not res.feasible and res.margin < 0
    assert res.limiting == "side"
    assert res.margin == pytest.approx(20.0 - 76.82285 / 2, abs=1e-4)
    assert "R_min must exceed 38.41 mm" in res.advice and "76.82 mm at any pose" in res.advice
    assert "advice" in res.to_json()


def test_infeasible_fit_limited_advice():
    design = load_design("compact_gripper")
    res = optimize(design, r_min=25.0, r_max=30.0)
    assert not res.feasible
    assert "R_max below" in res.advice
    assert res.margins["fit"] < 0 and "fit" in res.active


def test_not_converged_is_never_an_optimum():
    design = load_design("maeda2012")
    with pytest.raises(NotConvergedError) as err:
        optimize(design, r_min=45.0, r_max=50.0, max_iter=2)
    assert err.value.status


def test_same_input_same_json_but_timing():
    design = load_design("compact_gripper")
    a = optimize(design, r_min=22.0, r_max=26.0).to_json()
    b = optimize(design, r_min=22.0, r_max=26.0).to_json()
    a.pop("solve_time_s"), b.pop("solve_time_s")
    assert a == b


def test_select_pose_agrees_with_optimize_fixed_foam():
    design = load_design("maeda2012")
    for radius in (42.5, 44.0):
        sel = select_pose(design, radius=radius, exact=True)
        opt = optimize(design, radius=radius, foam=design.foam, condition="sound")
        assert sel.foam == design.foam == opt.foam
        assert sel.margin == pytest.approx(opt.margin, abs=1e-5)
        assert (sel.q1, sel.q2) == pytest.approx((opt.q1, opt.q2), abs=1e-3)
        ref = check_pose(design, sel.q1, sel.q2, radius=radius)
        for k in ("tip", "side", "soft", "soft_sound", "fit"):
            assert sel.margins[k] == pytest.approx(ref.margins[k], abs=1e-5)


def test_select_pose_in_a_loop_is_stable():
    design = load_design("maeda2012")
    first = select_pose(design, radius=43.0)
    for _ in range(3):
        again = select_pose(design, radius=43.0)
        assert again.margin == pytest.approx(first.margin, abs=1e-6)


@pytest.mark.parametrize("name", ["maeda2012", "compact_gripper"])
def test_select_pose_fast_is_certified_and_near_optimal(name):
    """The table's answer: within TOL of optimize, margins as check_pose, the gap reported."""
    design = load_design(name)
    tab = prepare(design)
    assert tab.c.size > 10 and tab.exact.any()
    rng = np.random.default_rng(7)
    for _ in range(12):
        c = rng.uniform(tab.c[0], tab.c[-1])
        w = rng.uniform(0.0, 4.0)
        lo, hi = 0.5 * (c - w), 0.5 * (c + w)
        fast = select_pose(design, r_min=lo, r_max=hi)
        assert fast.status == "certified" and 0.0 <= fast.gap <= TOL
        assert fast.to_json()["gap"] == fast.gap and fast.foam == design.foam
        opt = optimize(design, r_min=lo, r_max=hi, foam=design.foam, condition="sound")
        assert fast.margin >= opt.margin - TOL
        # the certificate is an upper bound on the optimum (optimize's, to its tolerance)
        assert opt.margin <= fast.margin + fast.gap + 1e-5
        ref = check_pose(design, fast.q1, fast.q2, r_min=lo, r_max=hi, foam=design.foam)
        for k in ("tip", "side", "soft", "soft_sound", "fit"):
            assert fast.margins[k] == pytest.approx(ref.margins[k], abs=1e-5)
        assert fast.feasible == ref.holds


def test_select_pose_fast_falls_back_to_exact():
    design = load_design("maeda2012")
    # a gap tolerance no interpolated answer meets: the exact path answers
    res = select_pose(design, r_min=50.13, r_max=55.0, tol=1e-12)
    exact = select_pose(design, r_min=50.13, r_max=55.0, exact=True)
    assert res.status == "optimal" and res.gap is None and "gap" not in res.to_json()
    assert res.margin == pytest.approx(exact.margin, abs=1e-9)
    # outside the table's span (no pose is feasible so far out): the exact path too
    tab = selector(design, design.max_strain).tables[design.foam]
    far = select_pose(design, radius=0.5 * tab.c[-1] + 5.0)
    assert far.status == "optimal" and far.gap is None and not far.feasible
    # a foam with no table is never built silently: the exact path answers
    other = select_pose(design, radius=44.0, foam=design.foam_bounds[0])
    assert other.status == "optimal"
    with pytest.raises(InvalidParameterError):
        select_pose(design, radius=44.0, tol=-1.0)


@pytest.mark.parametrize("kwargs", [dict(radius=-1.0), dict(r_min=45.0, r_max=40.0),
                                    dict(radius=40.0, foam=99.0),
                                    dict(radius=40.0, foam_bounds=(10.0, 5.0)),
                                    dict(radius=40.0, max_strain=1.5), dict(),
                                    dict(radius=40.0, tie_break="no")])
def test_bad_input_raises(kwargs):
    with pytest.raises(InvalidParameterError):
        optimize(load_design("maeda2012"), **kwargs)


def test_a_design_that_collides_at_every_pose_is_bad_input():
    """Links 100 m wide: adjacent fingers overlap at every pose (the gap sqrt(3) r_in - w/2 is
    negative for any r_in below w / (2 sqrt 3) = 28.9 m, and no part of this hand is that far
    out), so there is no start: an input error naming the design, not a solver failure."""
    d = load_design("maeda2012").replace(name="wide", link_width=1e5)
    with pytest.raises(InvalidParameterError, match="no collision-free pose"):
        optimize(d, radius=42.0)
