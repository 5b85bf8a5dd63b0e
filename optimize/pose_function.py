"""One pose's margin quantities as ONE compiled CasADi Function: ``select_pose``'s fast answer.

:func:`cagegrasp.optimize.evaluate.fast_quantities` evaluates the named pieces
of :mod:`cagegrasp.optimize.pieces` with numpy, vectorised over poses. For
one pose that is some thousand numpy calls on arrays of a few numbers, about
5 ms of per-call overhead for a few ten thousand flops. This module writes the
SAME algorithm, step by step, as one CasADi ``SX`` graph of the pose
(docs/geometry.md sections 3 and 4), evaluated by CasADi's virtual machine in
one call: the backend-neutral geometry (:mod:`cagegrasp.kinematics.geometry`,
:mod:`cagegrasp.kinematics.fit`, :func:`~cagegrasp.kinematics.soft_sound.axis_distances`)
with ``ops = CA``, and every data-dependent choice of the numpy path unrolled
into ``if_else`` selections at a fixed count:

* the region's points (``L``): the mask of :data:`~cagegrasp.optimize.evaluate.SIDE_MASK`
  row of the pose's region code is an input (0/1), so the region is decided in
  plain Python from the angles, exactly as the numpy path decides it;
* the peak and the soft part (``h_star``, ``D``, ``a``): the numpy loop over the
  points with its tie rules (:data:`~cagegrasp.tolerances.TIE_TOL`, lowest height);
* ``R_fit``: :func:`~cagegrasp.kinematics.fit.fit_radius_numeric` with the fast
  evaluator's settings (129 samples, the 2 best local maxima of the samples by a
  stable sort, 6 levels of 17 points, first maximum on ties: ``np.argmax``'s rule);
* ``S_axis``: :func:`~cagegrasp.kinematics.soft_sound.axis_certificate`: the
  sampled lower envelope's labels (``np.argmin``'s first-minimum rule), its
  label changes taken in order into :data:`CROSSING_SLOTS` slots, each located by
  the same 10 Illinois regula-falsi steps. A pose with more label changes than
  slots is flagged (output ``overflow``) and the caller falls back to the numpy
  path.

Every step is the numpy path's IEEE operation in the same order (``x ** 2`` is
``x * x`` in both, ``np.clip`` is ``min(max(.))``, a selection by ``if_else`` is
exact), so the outputs agree with ``fast_quantities`` at the same pose to
rounding: the tests assert 1e-9 mm over random poses of every bundled design.

The Function is built once per hand structure (the design vector ``d`` of
:mod:`cagegrasp.kinematics.parametric` is an input, as for
:func:`~cagegrasp.optimize.pieces.features_function`) and cached; its inputs are
packed into one vector and its outputs into one, so that a call converts one
array each way.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from cagegrasp.kinematics import geometry as geo
from cagegrasp.kinematics.backend import CA
from cagegrasp.kinematics.fit import fit_clearance
from cagegrasp.kinematics.geometry import Disc, Rect
from cagegrasp.kinematics.parametric import design_vector, parametric_parts, template_key
from cagegrasp.kinematics.pose_checks import collision_free, in_domain, palm_low
from cagegrasp.kinematics.soft_sound import CHAIN_SAMPLES, CROSSING_STEPS, axis_distances
from cagegrasp.optimize.evaluate import FIT_FAST, POINT_NAMES, R_TIE, SIDE_MASK
from cagegrasp.optimize.pieces import points as named_points
from cagegrasp.tolerances import FALSI_DEN_EPS, TIE_TOL
from cagegrasp.units import deg_to_rad

if TYPE_CHECKING:
    from cagegrasp.design.hand import HandDesign

SQRT3 = math.sqrt(3.0)
#: Label changes of the on-axis envelope the Function locates (``S_axis``); a pose
#: with more falls back to the numpy path. The bundled designs' table poses have at
#: most 4 (counted in tests/test_pose_function.py).
CROSSING_SLOTS = 6
#: The outputs, in order (mm; ``overflow`` 1.0 when the crossings exceed the slots).
OUTPUTS = ("d_tip", "L", "D", "a", "R_fit", "S_axis", "r_tip", "min_gap", "min_z", "overflow")


def _argmax_first(values, payloads):
    """``(max, payloads at the first maximiser)``: ``np.argmax``'s rule, unrolled."""
    best = values[0]
    out = list(payloads[0])
    for v, p in zip(values[1:], payloads[1:]):
        take = v > best
        best = ca.if_else(take, v, best)
        out = [ca.if_else(take, x, o) for x, o in zip(p, out)]
    return best, out


def _fit(h_open, eff, knuckles, samples: int, refine: int, points: int, levels: int):
    """``R_fit``: :func:`cagegrasp.kinematics.fit.fit_radius_numeric`, unrolled for one pose."""
    lin = np.linspace(0.0, 1.0, samples)
    zs = [float(t) * h_open for t in lin]
    f = [fit_clearance(z, eff, knuckles, CA) for z in zs]
    best, (best_z,) = _argmax_first(f, [(z,) for z in zs])
    ninf = -ca.inf
    peaks = []
    for i in range(samples):
        left = f[i - 1] if i > 0 else ninf
        right = f[i + 1] if i < samples - 1 else ninf
        peaks.append(ca.if_else(ca.logic_and(f[i] >= left, f[i] >= right), f[i], ninf))
    # the ``refine`` best peaks by a stable sort of -peak: the first index of the max,
    # then the first index of the max among the others, ...
    chosen = []
    for _ in range(min(refine, samples)):
        have, val, idx = ca.SX(0), ninf, ca.SX(0)
        for i in range(samples):
            cand = ca.SX(1)
            for c in chosen:
                cand = ca.logic_and(cand, c != i)
            take = ca.logic_and(cand, ca.logic_or(ca.logic_not(have), peaks[i] > val))
            val = ca.if_else(take, peaks[i], val)
            idx = ca.if_else(take, float(i), idx)
            have = ca.logic_or(have, cand)
        chosen.append(idx)
    step = h_open / (samples - 1)
    centres = [c * step for c in chosen]
    half = step
    v = np.linspace(-1.0, 1.0, points)
    for _ in range(levels):
        found = []
        for centre in centres:
            zz = [ca.fmin(ca.fmax(centre + float(t) * half, 0.0), h_open) for t in v]
            fz = [fit_clearance(z, eff, knuckles, CA) for z in zz]
            fk, (ck,) = _argmax_first(fz, [(z,) for z in zz])
            found.append((fk, ck))
        centres = [ck for _, ck in found]
        for fk, ck in found:  # brackets in order of their samples: the first wins ties
            take = fk > best
            best, best_z = ca.if_else(take, fk, best), ca.if_else(take, ck, best_z)
        half = half * 2.0 / (points - 1)
    return best


def _select(index, values):
    """``values[index]`` for an SX ``index`` (exact: one term is taken)."""
    out = values[0]
    for b in range(1, len(values)):
        out = ca.if_else(index == b, values[b], out)
    return out


def _axis(h_open, soft, knuckles, samples: int, slots: int):
    """``(S_axis, overflow)``: :func:`~cagegrasp.kinematics.soft_sound.axis_certificate`
    unrolled for one pose (module docstring)."""
    lin = np.linspace(0.0, 1.0, samples)
    labels, mins = [], []
    for t in lin:
        ds = axis_distances(float(t) * h_open, soft, knuckles, CA)
        lv, lab = ds[0], ca.SX(0)
        for b in range(1, len(ds)):  # np.argmin: the first minimum
            take = ds[b] < lv
            lv, lab = ca.if_else(take, ds[b], lv), ca.if_else(take, float(b), lab)
        labels.append(lab)
        mins.append(lv)
    value, top = mins[0], mins[-1]
    value = ca.if_else(top > value, top, value)
    change = [labels[i] != labels[i + 1] for i in range(samples - 1)]
    count, before = ca.SX(0), []
    for c in change:
        before.append(count)
        count = count + c
    best = -ca.inf

    def diff(z, a, b):
        ds = axis_distances(z, soft, knuckles, CA)
        return _select(a, ds), _select(b, ds)

    for k in range(slots):
        lo_t, hi_t, a, b = ca.SX(0), ca.SX(0), ca.SX(0), ca.SX(0)
        for i, c in enumerate(change):  # the k-th change (exact: one term is nonzero)
            at = ca.logic_and(c, before[i] == k)
            lo_t = lo_t + ca.if_else(at, float(lin[i]), 0.0)
            hi_t = hi_t + ca.if_else(at, float(lin[i + 1]), 0.0)
            a = a + ca.if_else(at, labels[i], 0.0)
            b = b + ca.if_else(at, labels[i + 1], 0.0)
        lo, hi = lo_t * h_open, hi_t * h_open
        da, db = diff(lo, a, b)
        f_lo = da - db
        da, db = diff(hi, a, b)
        f_hi = da - db
        z_best = ca.if_else(ca.fabs(f_lo) <= ca.fabs(f_hi), lo, hi)
        f_best = ca.fmin(ca.fabs(f_lo), ca.fabs(f_hi))
        for _ in range(CROSSING_STEPS):  # regula falsi, Illinois variant, as the numpy path
            den = f_hi - f_lo
            t = ca.if_else(ca.fabs(den) > FALSI_DEN_EPS,
                           f_lo / ca.if_else(den == 0.0, 1.0, den), -0.5)
            mid = lo - ca.fmin(ca.fmax(t, -1.0), 0.0) * (hi - lo)
            da, db = diff(mid, a, b)
            f_m = da - db
            better = ca.fabs(f_m) < f_best
            z_best = ca.if_else(better, mid, z_best)
            f_best = ca.if_else(better, ca.fabs(f_m), f_best)
            left = f_m * f_lo > 0.0
            f_hi, f_lo = ca.if_else(left, 0.5 * f_hi, f_m), ca.if_else(left, f_m, 0.5 * f_lo)
            lo, hi = ca.if_else(left, mid, lo), ca.if_else(left, hi, mid)
        da, db = diff(z_best, a, b)
        cross = ca.fmax(da, db)
        best = ca.if_else(ca.logic_and(count > k, cross > best), cross, best)
    value = ca.if_else(best > value, best, value)   # np.maximum (no NaN here)
    return value, count > slots


@functools.lru_cache(maxsize=8)
def _build(st, design: HandDesign, slots: int) -> ca.Function:
    q, d, parts, sc = parametric_parts(design)
    x = ca.SX.sym("x", 3 + len(POINT_NAMES))   # foam, max_strain, beta2 > 0, the region's side mask
    foam, ms, top, side = x[0], x[1], x[2], [x[3 + i] for i in range(len(POINT_NAMES))]
    ht, hw = sc.half_thickness, 0.5 * sc.link_width
    rect = lambda rc, t: Rect(rc.cr, rc.cz, rc.ar, rc.az, rc.nr, rc.nz, rc.hs, t)  # noqa: E731
    rigid = tuple(rect(rc, ht) for rc in parts.rigid)
    knuckles = tuple(Disc(dc.cr, dc.cz, ht) for dc in parts.knuckles)
    pts = named_points(parts, sc)
    r_tip = ca.if_else(top, pts["T2top"][0], pts["T2bot"][0])
    h_open = ca.if_else(top, pts["T2top"][1], pts["T2bot"][1])
    r_max = -ca.inf
    for i, p in enumerate(POINT_NAMES):
        r_max = ca.fmax(r_max, ca.if_else(side[i], pts[p][0], -ca.inf))
    L = SQRT3 * r_max - hw
    soft = tuple(rect(rc, ht + foam) for rc in parts.soft_axes)
    best_room, h_star, D, a = -ca.inf, ca.SX(0), ca.SX(0), ca.SX(0)
    for i, p in enumerate(POINT_NAMES):  # the peak: evaluate.fast_quantities's loop
        tied = ca.logic_and(side[i], pts[p][0] >= r_max - R_TIE)
        h = ca.SX(0) if p == "B" else pts[p][1]
        los = [geo.rect_r_lo(rc, h, CA) for rc in soft]
        room, Dp, ap = geo.soft_room_at(h, soft, CA, los)
        take = ca.logic_and(tied, ca.logic_or(
            room > best_room + TIE_TOL,
            ca.logic_and(ca.fabs(room - best_room) <= TIE_TOL, h < h_star)))
        best_room = ca.if_else(take, room, best_room)
        h_star, D, a = ca.if_else(take, h, h_star), ca.if_else(take, Dp, D), ca.if_else(take, ap, a)
    r_eff = ht + (1.0 - ms) * foam
    eff = tuple(rect(rc, ca.fmax(ht, r_eff)) for rc in parts.soft_axes)
    min_gap = geo.min_gap(rigid, knuckles, sc.link_width, CA)
    min_z = palm_low(rigid, knuckles, soft, CA)
    R_fit = _fit(h_open, eff, knuckles, **FIT_FAST)
    S_axis, overflow = _axis(h_open, soft, knuckles, CHAIN_SAMPLES, slots)
    out = ca.vertcat(SQRT3 * r_tip, L, D, a, R_fit, S_axis, r_tip, min_gap, min_z, overflow)
    return ca.Function("pose_quantities", [q, d, x], [out])


def pose_function(design: HandDesign, slots: int = CROSSING_SLOTS) -> ca.Function:
    """``f(q[2] rad, d, x) -> OUTPUTS``, built once per hand structure (module docstring).

    ``x = (foam mm, max_strain, [beta2 > 0], side mask of the pose's region (6 x 0/1))``.
    """
    return _build(*template_key(design), slots)


@dataclass(frozen=True)
class PoseQuantities:
    """The quantities of one pose that its margins read (mm; :data:`OUTPUTS`), as
    ``fast_quantities``'s fields (1-element arrays), ``cut_clear`` ``-inf`` (no cuts)."""

    d_tip: np.ndarray
    L: np.ndarray
    D: np.ndarray
    a: np.ndarray
    R_fit: np.ndarray
    S_axis: np.ndarray
    cut_clear: np.ndarray
    applicable: np.ndarray
    collision_free: np.ndarray


def pose_quantities(design: HandDesign, q1_deg: float, q2_deg: float, foam: float,
                    max_strain: float) -> PoseQuantities | None:
    """The margin quantities of one pose (deg, mm) by ONE call of :func:`pose_function`.

    ``None`` when the pose's on-axis envelope has more label changes than the
    Function's slots (the caller then uses ``fast_quantities``).
    """
    q1, q2 = float(q1_deg), float(q2_deg)
    code = 4 * (q1 >= 0.0) + 2 * (q2 >= 0.0) + (q1 + q2 > 0.0)
    x = np.empty(3 + len(POINT_NAMES))
    x[0], x[1], x[2] = foam, max_strain, float(q1 + q2 > 0.0)
    x[3:] = SIDE_MASK[code]
    q = deg_to_rad(np.array([q1, q2]))
    v = np.asarray(pose_function(design)(q, design_vector(design), x)).ravel()
    if v[9] != 0.0:
        return None
    one = lambda i: v[i:i + 1]  # noqa: E731
    r_tip, min_gap, min_z = one(6), one(7), one(8)
    return PoseQuantities(one(0), one(1), one(2), one(3), one(4), one(5), np.array([-np.inf]),
                          np.atleast_1d(in_domain(q1, q2)),
                          np.atleast_1d(collision_free(r_tip, min_gap, min_z)))
