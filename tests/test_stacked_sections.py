"""The numpy path's stacked forms of the section functions (kinematics/geometry.py).

``rects_r_lo`` evaluates ``_edge_r_at`` once on every rectangle's edges stacked, and
``NP.stack`` and ``stack_rows`` build the candidates' and the parts' arrays by rows in
one call where they can (``float_rows``): they must give the numbers of the plain forms
(``rect_r_lo`` per rectangle, numpy's ``vstack`` of the broadcast items) bit for bit, signed zeros and
NaN included, at heights of every shape the library uses: one per pose, a stack of
candidates per pose, a number. The plain forms are checked against a section worked
by hand (a tilted rectangle cut by a horizontal line).
"""

import math

import numpy as np
import pytest

from cagegrasp.design.hand import load_design
from cagegrasp.kinematics import geometry as geo
from cagegrasp.kinematics.backend import BIG, NP, float_rows
from cagegrasp.kinematics.hand_model import hand_model
from cagegrasp.units import deg_to_rad


def _bits(a):
    return np.ascontiguousarray(np.asarray(a, float)).tobytes()


def _parts(name, seed, n):
    d = load_design(name)
    rng = np.random.default_rng(seed)
    q1 = rng.uniform(*d.q1_limits, n)
    q2 = rng.uniform(*d.q2_limits, n)
    parts = hand_model(d).parts(deg_to_rad(q1), deg_to_rad(q2))
    return d, rng, parts, parts.soft(d.half_thickness + rng.uniform(*d.foam_bounds, n))


def test_plain_section_by_hand():
    # axis tilted 30 deg: a = (-sin 30, cos 30), n = (cos 30, sin 30); centre (50, 40),
    # hs = 20, ht = 5. At z = 40 the line through the centre cuts the inner face
    # (t = -ht) at r = 50 - ht / cos 30 - ... : solve c + s a - ht n = (r, 40) for s, r.
    b = math.radians(30.0)
    rc = geo.Rect(np.array([50.0]), np.array([40.0]), np.array([-math.sin(b)]), np.array([math.cos(b)]),
                  np.array([math.cos(b)]), np.array([math.sin(b)]), np.array([20.0]), np.array([5.0]))
    s = 5.0 * math.sin(b) / math.cos(b)          # 40 + s cos b - 5 sin b = 40
    r = 50.0 - s * math.sin(b) - 5.0 * math.cos(b)
    assert float(geo.rect_r_lo(rc, np.array([40.0]), NP)[0]) == pytest.approx(r, abs=1e-12)
    assert float(geo.rects_r_lo([rc], np.array([40.0]))[0][0]) == pytest.approx(r, abs=1e-12)
    assert float(geo.rect_r_lo(rc, np.array([90.0]), NP)[0]) == BIG   # above the top corner


@pytest.mark.parametrize("name", ["maeda2012", "compact_gripper"])
def test_rects_r_lo_equal_rect_r_lo(name):
    n = 30
    d, rng, parts, soft = _parts(name, 3, n)
    rects = list(parts.rigid) + list(soft)
    corner_z = np.stack([z for rc in rects for _, z in rc.corners()])   # heights on the corners
    heights = [rng.uniform(-20.0, 200.0, n), np.zeros(n), -np.zeros(n),
               np.vstack([rng.uniform(-20.0, 200.0, (40, n)), corner_z]), np.array(35.0)]
    nan = rng.uniform(0.0, 150.0, (5, n))
    nan[2, 4] = np.nan
    heights.append(nan)
    for h in heights:
        for group in (rects, rects[:1], list(soft)):
            fast = geo.rects_r_lo(group, h)
            assert len(fast) == len(group)
            for rc, v in zip(group, fast):
                plain = geo.rect_r_lo(rc, h, NP)
                assert np.shape(v) == np.shape(plain)
                assert _bits(v) == _bits(plain)


def test_rects_r_lo_numbers_fall_back():
    rc = geo.Rect(50.0, 40.0, -0.5, math.sqrt(0.75), math.sqrt(0.75), 0.5, 20.0, 5.0)
    h = np.array([30.0, 40.0, 70.0])
    assert _bits(geo.rects_r_lo([rc], h)[0]) == _bits(geo.rect_r_lo(rc, h, NP))


def _vstack(items, n):
    """The rows by numpy's own ``vstack`` of each item broadcast to ``(n,)`` as float: the
    plain form ``NP.stack`` and ``stack_rows`` must equal."""
    return np.vstack([np.broadcast_to(np.asarray(x, dtype=float), (n,)) for x in items])


@pytest.mark.parametrize("name", ["maeda2012", "compact_gripper"])
def test_stack_equals_vstack(name):
    n = 7
    d, rng, parts, soft = _parts(name, 4, n)
    r_tip, h_open = geo.tip_opening(parts.rigid[2], NP)
    items = (geo.rigid_candidate_heights(parts.rigid, parts.knuckles, h_open, NP)
             + geo.soft_candidate_heights(soft, NP))
    items[3] = items[3].copy()
    items[3][1] = -0.0
    assert float_rows(items) is not None   # float arrays of one length: the one-call path
    assert _bits(NP.stack(items)) == _bits(_vstack(items, n))
    mixed = items[:3] + [1.5]   # a number among the arrays: the copy loop's broadcast
    assert float_rows(mixed) is None and _bits(NP.stack(mixed)) == _bits(_vstack(mixed, n))
    flags = items[:3] + [items[0] > items[1]]   # a boolean array: converted to float
    assert _bits(NP.stack(flags)) == _bits(_vstack(flags, n))
    assert float_rows(items[:2] + [items[0][:3]]) is None   # different lengths


def _plain_corners(rc):
    """The corners as the backend-neutral form writes them: ``c + (s hs) a + (t ht) n``."""
    return [(rc.cr + ss * rc.hs * rc.ar + tt * rc.ht * rc.nr, rc.cz + ss * rc.hs * rc.az + tt * rc.ht * rc.nz)
            for ss, tt in ((-1, -1), (1, -1), (1, 1), (-1, 1))]


def test_numeric_corners_equal_the_plain_form():
    rng = np.random.default_rng(12)
    n = 200
    f = [rng.uniform(-80.0, 80.0, n) for _ in range(8)]
    f[2][:5] = 0.0          # zero and negative-zero products and sums
    f[3][5:10] = -0.0
    f[6][10:15] = 0.0
    f[0][15:20] = -0.0
    f[7] = 4.25             # a number among the arrays (the design's half thickness)
    rc = geo.Rect(*f)
    for (r, z), (pr, pz) in zip(rc.corners(), _plain_corners(rc)):
        assert _bits(r) == _bits(pr) and _bits(z) == _bits(pz)
    # by hand: an upright rectangle (a = (0, 1), n = (1, 0)) centred at (10, 20), hs 5, ht 2
    up = geo.Rect(10.0, 20.0, 0.0, 1.0, 1.0, 0.0, 5.0, 2.0)
    assert [(float(r), float(z)) for r, z in up.corners()] == [(8.0, 15.0), (8.0, 25.0), (12.0, 25.0), (12.0, 15.0)]


def test_symbolic_corners_keep_the_plain_form():
    import casadi as ca

    x = ca.SX.sym("x", 8)
    rc = geo.Rect(*[x[i] for i in range(8)])
    fn = ca.Function("c", [x], [ca.vertcat(*[v for c in rc.corners() for v in c])])
    ref = ca.Function("p", [x], [ca.vertcat(*[v for c in _plain_corners(rc) for v in c])])
    assert str(fn.call([x])[0]) == str(ref.call([x])[0])


def test_stack_rows_equal_vstack():
    from cagegrasp.kinematics.backend import stack_rows

    rng = np.random.default_rng(2)
    a, b = rng.uniform(-5.0, 5.0, 6), rng.uniform(-5.0, 5.0, 6)
    b[2] = -0.0
    assert float_rows([a, b, a]) is not None   # the one-call path is taken there
    for values in ([a, b, a], [a, 2.5, b], [a, b[:1], b], [a, np.arange(6), b], [np.arange(6), np.arange(6)]):
        got = stack_rows(values, 6)
        assert got.dtype == np.float64 and _bits(got) == _bits(_vstack(values, 6))
