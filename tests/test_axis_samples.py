"""The on-axis certificate's fast sampled distances (kinematics/soft_sound.py).

``_sampled_distances`` writes out, for speed, what ``axis_distances`` computes
through ``rect_signed_distance``; ``_first_argmin`` replaces ``np.argmin``. The
certificate reads the nearest body from them, so both must agree with the plain
forms exactly (bit for bit), at random poses of both bundled hands and heights
spanning the opening, including heights beyond it and NaN (argmin's rule).
``_pair_distances`` (the crossings' regula falsi) computes two bodies per crossing:
they must be the plain form's entries for those bodies, bit for bit; ``_envelope`` (the
nearest body and the end rows in one pass) must equal ``np.argmin`` and the plain rows. The fit sphere's
maximisation (kinematics/fit.py) writes ``fit_clearance`` out in place the same way: its
sampled maximum must be ``fit_clearance``'s at the same heights, bit for bit.
"""

import numpy as np
import pytest

from cagegrasp.design.hand import load_design
from cagegrasp.kinematics.backend import NP
from cagegrasp.kinematics.fit import fit_clearance, fit_radius_numeric
from cagegrasp.kinematics.hand_model import hand_model
from cagegrasp.kinematics.soft_sound import (
    AXIS_BODIES,
    _envelope,
    _first_argmin,
    _pair_distances,
    _sampled_distances,
    axis_distances,
)
from cagegrasp.units import deg_to_rad


def _random_parts(name, seed, n):
    """``(design, rng, parts)``: a bundled hand's parts at ``n`` random poses in its limits."""
    d = load_design(name)
    rng = np.random.default_rng(seed)
    q1 = rng.uniform(*d.q1_limits, n)
    q2 = rng.uniform(*d.q2_limits, n)
    return d, rng, hand_model(d).parts(deg_to_rad(q1), deg_to_rad(q2))


@pytest.mark.parametrize("name", ["maeda2012", "compact_gripper"])
def test_sampled_distances_equal_the_plain_ones(name):
    n = 40
    d, rng, parts = _random_parts(name, 5, n)
    soft = parts.soft(d.half_thickness + rng.uniform(*d.foam_bounds, n))
    zs = np.linspace(-0.1, 1.2, 33)[:, None] * rng.uniform(20.0, 150.0, n)[None, :]
    fast = _sampled_distances(zs, soft, parts.knuckles)
    plain = np.stack([np.broadcast_to(np.asarray(v, float), zs.shape)
                      for v in axis_distances(zs, soft, parts.knuckles, NP)])
    assert fast.shape == plain.shape
    assert np.array_equal(fast, plain)
    assert np.array_equal(_first_argmin(fast), np.argmin(plain, axis=0))
    ties = np.stack([plain[1], plain[1], plain[0]])  # equal rows: the first index, as argmin
    assert np.array_equal(_first_argmin(ties), np.argmin(ties, axis=0))
    plain[2, 3, 4] = np.nan
    assert np.array_equal(_first_argmin(plain), np.argmin(plain, axis=0))


@pytest.mark.parametrize("name", ["maeda2012", "compact_gripper"])
def test_envelope_equals_the_plain_argmin_and_ends(name):
    """``_envelope`` (one pass over the bodies) against ``np.argmin`` of the plain
    distances and their first and last rows, with and without a NaN height."""
    n = 40
    d, rng, parts = _random_parts(name, 6, n)
    soft = parts.soft(d.half_thickness + rng.uniform(*d.foam_bounds, n))
    zs = np.linspace(0.0, 1.0, 65)[:, None] * rng.uniform(20.0, 150.0, n)[None, :]
    for nan in (False, True):
        if nan:
            zs[7, 3] = np.nan
        plain = np.stack([np.broadcast_to(np.asarray(v, float), zs.shape)
                          for v in axis_distances(zs, soft, parts.knuckles, NP)])
        lab, ends = _envelope(zs, soft, parts.knuckles)
        assert np.array_equal(lab, np.argmin(plain, axis=0))
        assert np.array_equal(ends, plain[:, [0, -1]])


@pytest.mark.parametrize("name", ["maeda2012", "compact_gripper"])
def test_pair_distances_equal_the_plain_ones(name):
    n, m = 30, 200
    d, rng, parts = _random_parts(name, 8, n)
    soft = parts.soft(d.half_thickness + rng.uniform(*d.foam_bounds, n))
    poses = rng.integers(0, n, m)
    a, b = rng.integers(0, len(AXIS_BODIES), m), rng.integers(0, len(AXIS_BODIES), m)
    a[:len(AXIS_BODIES)] = np.arange(len(AXIS_BODIES))   # every body on both sides
    b[-len(AXIS_BODIES):] = np.arange(len(AXIS_BODIES))
    diff = _pair_distances(a, b, poses, n, soft, parts.knuckles)
    for z in (rng.uniform(-5.0, 150.0, m), np.zeros(m)):
        da, db = diff(z)
        zz = np.broadcast_to(z[:, None], (m, n))   # every crossing's height at every pose
        plain = np.stack([np.broadcast_to(np.asarray(v, float), (m, n))
                          for v in axis_distances(zz, soft, parts.knuckles, NP)])
        assert np.array_equal(da, plain[a, np.arange(m), poses])
        assert np.array_equal(db, plain[b, np.arange(m), poses])


@pytest.mark.parametrize("name", ["maeda2012", "compact_gripper"])
def test_fit_samples_equal_fit_clearance(name):
    n, samples = 40, 33
    d, rng, parts = _random_parts(name, 9, n)
    eff = parts.effective(d.half_thickness + 0.5 * rng.uniform(*d.foam_bounds, n))
    h_open = rng.uniform(20.0, 150.0, n)
    R, z = fit_radius_numeric(h_open, eff, parts.knuckles, samples=samples, refine=1, levels=0)
    zs = np.linspace(0.0, 1.0, samples)[:, None] * h_open[None, :]
    plain = fit_clearance(zs, eff, parts.knuckles, NP)
    assert np.array_equal(R, plain.max(axis=0))
    assert np.array_equal(z, zs[plain.argmax(axis=0), np.arange(n)])


def _plain_falsi(lo, hi, diff):
    """The crossings' regula falsi with every crossing kept for every step (the form
    before crossings at ``|d_a - d_b| = 0`` were dropped)."""
    from cagegrasp.kinematics.soft_sound import CROSSING_STEPS
    from cagegrasp.tolerances import FALSI_DEN_EPS

    da, db = diff(lo)
    f_lo = da - db
    da, db = diff(hi)
    f_hi = da - db
    z_best = np.where(np.abs(f_lo) <= np.abs(f_hi), lo, hi)
    f_best = np.minimum(np.abs(f_lo), np.abs(f_hi))
    for _ in range(CROSSING_STEPS):
        den = f_hi - f_lo
        t = np.where(np.abs(den) > FALSI_DEN_EPS, f_lo / np.where(den == 0.0, 1.0, den), -0.5)
        mid = lo - np.clip(t, -1.0, 0.0) * (hi - lo)
        da, db = diff(mid)
        f_m = da - db
        better = np.abs(f_m) < f_best
        z_best, f_best = np.where(better, mid, z_best), np.where(better, np.abs(f_m), f_best)
        left = f_m * f_lo > 0.0
        f_hi = np.where(left, 0.5 * f_hi, f_m)
        f_lo = np.where(left, f_m, 0.5 * f_lo)
        lo, hi = np.where(left, mid, lo), np.where(left, hi, mid)
    return z_best, f_best


@pytest.mark.parametrize("name, n", [("maeda2012", 1), ("maeda2012", 300), ("compact_gripper", 2),
                                     ("compact_gripper", 300)])
def test_crossings_dropped_at_zero_keep_every_height(name, n):
    """``_locate_crossings`` drops a crossing once ``|d_a - d_b|`` is 0 (all at once, or by
    compacting a large set): every height must be the plain loop's, bit for bit, and at
    each crossing the two bodies' distances agree to the plain loop's residual."""
    from cagegrasp.kinematics.soft_sound import COMPACT_MIN, _locate_crossings

    d, rng, parts = _random_parts(name, 10, n)
    soft = parts.soft(d.half_thickness + rng.uniform(*d.foam_bounds, n))
    h = rng.uniform(40.0, 150.0, n)
    zs = np.linspace(0.0, 1.0, 65)[:, None] * h[None, :]
    lab, _ = _envelope(zs, soft, parts.knuckles)
    si, sj = np.nonzero(lab[1:] != lab[:-1])
    a, b = lab[si, sj], lab[si + 1, sj]
    lo, hi = zs[si, sj], zs[si + 1, sj]
    diff = _pair_distances(a, b, sj, n, soft, parts.knuckles)
    pairs = []
    z = _locate_crossings(lo, hi, diff, lambda sel: pairs.append(sel.size)
                          or _pair_distances(a[sel], b[sel], sj[sel], n, soft, parts.knuckles))
    want, resid = _plain_falsi(lo, hi, diff)
    assert z.tobytes() == want.tobytes()
    da, db = diff(z)
    assert np.array_equal(np.abs(da - db), resid)
    if si.size >= 2 * COMPACT_MIN:
        assert pairs   # a large set was compacted at least once
    assert np.count_nonzero(resid == 0.0) > 0   # some crossings do reach 0 (linear pieces)


@pytest.mark.parametrize("name, samples, fit_samples", [("maeda2012", 129, 129), ("compact_gripper", 65, 33),
                                                        ("maeda2012", 65, 33)])
def test_shared_samples_equal_each_computed_alone(name, samples, fit_samples):
    """``axis_samples`` computes the certificate's body rows and the fit's sampled clearance
    in one pass: the rows must be ``_body_rows``' and the clearance ``fit_clearance``'s at
    the fit's own heights, and the fit and the certificate given them must return what
    they return alone, bit for bit; parts of other axes share nothing."""
    from cagegrasp.kinematics.soft_sound import _body_rows, axis_certificate, axis_samples

    n = 25
    d, rng, parts = _random_parts(name, 11, n)
    foam = rng.uniform(*d.foam_bounds, n)
    soft = parts.soft(d.half_thickness + foam)
    eff = parts.effective(d.half_thickness + (1.0 - d.max_strain) * foam)
    h = rng.uniform(20.0, 150.0, n)
    sh = axis_samples(h, soft, eff, parts.knuckles, samples, fit_samples)
    zs = np.linspace(0.0, 1.0, samples)[:, None] * h[None, :]
    for got, want in zip(sh.rows, _body_rows(zs, soft, parts.knuckles), strict=True):
        assert got.tobytes() == want.tobytes()
    zf = np.linspace(0.0, 1.0, fit_samples)[:, None] * h[None, :]
    assert sh.fit.tobytes() == np.asarray(fit_clearance(zf, eff, parts.knuckles, NP)).tobytes()
    kw = {"samples": fit_samples, "refine": 2, "points": 9, "levels": 4}
    for a, b in zip(fit_radius_numeric(h, eff, parts.knuckles, **kw, sampled=sh.fit),
                    fit_radius_numeric(h, eff, parts.knuckles, **kw)):
        assert a.tobytes() == b.tobytes()
    alone = axis_certificate(h, soft, parts.knuckles, samples=samples, chains=True)
    with_rows = axis_certificate(h, soft, parts.knuckles, samples=samples, chains=True, shared=sh)
    assert alone.value.tobytes() == with_rows.value.tobytes()
    assert alone.height.tobytes() == with_rows.height.tobytes() and alone.chains == with_rows.chains
    other = tuple(r.with_half_thickness(r.ht) for r in parts.rigid)   # the cuboids' own axes
    assert axis_samples(h, soft, other, parts.knuckles, samples, fit_samples) is None
    assert axis_samples(h, soft, eff, parts.knuckles, samples, fit_samples + 1) is None
