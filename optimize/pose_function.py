"""One pose's margin quantities as ONE compiled CasADi Function: ``select_pose``'s fast answer.

:func:`cagegrasp.optimize.evaluate.fast_quantities` evaluates the named pieces
of :mod:`cagegrasp.optimize.pieces` with numpy, vectorised over poses. For
one pose that is some thousand numpy calls on arrays of a few numbers, about
5 ms of per-call overhead for a few ten thousand flops. This module writes the
SAME algorithm, step by step, as one CasADi ``SX`` graph of the pose
(docs/geometry.md sections 3 and 4), evaluated by CasADi's virtual machine in
one call: the backend-neutral geometry (:mod:`cagegrasp.kinematics.geometry`,
:mod:`cagegrasp.kinematics.fit`, :func:`~cagegrasp.kinematics.soft_sound.axis_distances`)
with ``ops = CA_VALUE`` (:data:`~cagegrasp.kinematics.backend.CA` without the
derivative guard), and every data-dependent choice of the numpy path unrolled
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
:func:`~cagegrasp.optimize.pieces.features_function`) and cached: 0.7-0.9 s, once
per process (:class:`~cagegrasp.optimize.select.Selector` builds it with its
table; the per-height pieces are small SX Functions whose graphs CasADi copies,
:func:`_inlined`). It has about 37,700 instructions after CasADi's common
subexpression elimination (``R_fit`` 24,200, ``S_axis`` 16,900 of them); one
evaluation takes about 0.09 ms on a 2-core Xeon, called through CasADi's buffer
interface (:class:`PoseEvaluator`: one buffer per thread, no array conversion).
C code generation of the same Function compiled with ``gcc -O1`` was measured no
faster (0.11 ms) and takes 28 s to compile, so the virtual machine is used.
"""

from __future__ import annotations

import functools
import math
import threading
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from cagegrasp.kinematics import geometry as geo
from cagegrasp.kinematics.backend import CA_VALUE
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
    from cagegrasp.optimize.evaluate import FastQuantities

SQRT3 = math.sqrt(3.0)
#: Label changes of the on-axis envelope the Function locates (``S_axis``); a pose
#: with more falls back to the numpy path. Of 3,000 random poses of each bundled design,
#: the valid ones had at most 4 changes, 4 at about 3 poses in 1000 (measured).
CROSSING_SLOTS = 3
#: The outputs, in order (mm; ``overflow`` 1.0 when the crossings exceed the slots).
OUTPUTS = ("d_tip", "L", "D", "a", "R_fit", "S_axis", "r_tip", "min_gap", "min_z", "overflow")


def _argmax(values):
    """``(max, index of the first maximiser)``: ``np.argmax``'s rule, unrolled.

    The index is the largest ``i`` at which the running maximum strictly rose (a
    later rise has a larger ``i``): ``fmax(idx, [v_i > max_{j<i} v_j] i)``, exact on small
    integers; the maximum by ``fmax`` (``np.max``: no NaN arises here).
    """
    best, idx = values[0], ca.SX(0)
    for i, v in enumerate(values[1:], 1):
        idx = ca.fmax(idx, ca.if_else(v > best, float(i), 0.0))
        best = ca.fmax(best, v)
    return best, idx


_RECT_FIELDS = ("cr", "cz", "ar", "az", "nr", "nz", "hs", "ht")


def _inlined(expr, rects, discs):
    """``z -> expr(z, rects, discs)`` (a list of SX) through a small SX Function of ``z`` and
    the parts' fields, called on the actual fields: CasADi copies its graph in C++ (the
    same operations), where Python would build every node again at each height (the
    build is about 3x faster)."""
    z = ca.SX.sym("z")
    p = ca.SX.sym("p", len(_RECT_FIELDS) * len(rects) + 3 * len(discs))
    k = iter(range(p.numel()))
    rs = [Rect(*[p[next(k)] for _ in _RECT_FIELDS]) for _ in rects]
    ds = [Disc(*[p[next(k)] for _ in range(3)]) for _ in discs]
    fn = ca.Function("piece", [z, p], [ca.vertcat(*expr(z, rs, ds))])
    actual = ca.vertcat(*[getattr(r, f) for r in rects for f in _RECT_FIELDS],
                        *[v for d in discs for v in (d.cr, d.cz, d.radius)])
    return lambda zz: ca.vertsplit(fn(zz, actual))


def _fit(h_open, eff, knuckles, samples: int, refine: int, points: int, levels: int):
    """``R_fit``: :func:`cagegrasp.kinematics.fit.fit_radius_numeric`, unrolled for one pose.

    ``np.linspace(0, 1, samples)`` and ``np.linspace(-1, 1, points)`` are dyadic
    here (``i / 128``, ``-1 + i / 8``), so a height is recomputed exactly from its index.
    """
    ops = CA_VALUE
    lin = np.linspace(0.0, 1.0, samples)
    v = np.linspace(-1.0, 1.0, points)
    assert np.array_equal(lin, np.arange(samples) / (samples - 1))      # dyadic: exact indices
    assert np.array_equal(v, -1.0 + np.arange(points) * (2.0 / (points - 1)))
    clear = _inlined(lambda z, r, d: [fit_clearance(z, r, d, ops)], eff, knuckles)
    f = [clear(float(t) * h_open)[0] for t in lin]
    best, i1 = _argmax(f)
    ninf = -ca.inf
    peaks = []
    for i in range(samples):
        left = f[i - 1] if i > 0 else ninf
        right = f[i + 1] if i < samples - 1 else ninf
        peaks.append(ca.if_else(ca.logic_and(f[i] >= left, f[i] >= right), f[i], ninf))
    # the ``refine`` best peaks by numpy's stable argsort of -peak: the first index of the
    # maximum (the samples' first maximiser, ``i1``: every maximiser is a peak), then the
    # first index of the maximum among the others (a non-peak, -inf, when there is one
    # peak only: the lowest index other than the first)
    assert refine == 2, "the unrolled stable sort takes the two best peaks"
    _, j = _argmax([ca.if_else(i1 == i, ninf, p) for i, p in enumerate(peaks)])
    chosen = (i1, ca.if_else(j == i1, i1 + 1.0, j))
    step = h_open / (samples - 1)
    centres = [(c * step, None) for c in chosen]
    half = step
    mid = int(np.flatnonzero(v == 0.0)[0])
    for _ in range(levels):
        found = []
        for centre, f_centre in centres:
            fz = [clear(ops.fmin(ops.fmax(centre + float(t) * half, 0.0), h_open))[0]
                  if not (i == mid and f_centre is not None)
                  else f_centre       # clip(centre + 0 half) is the centre: its value is known
                  for i, t in enumerate(v)]
            fk, k = _argmax(fz)
            vk = k * (2.0 / (points - 1)) - 1.0                     # v[k], exactly
            found.append((fk, ops.fmin(ops.fmax(centre + vk * half, 0.0), h_open)))
        centres = [(ck, fk) for fk, ck in found]
        for fk, _ in found:  # brackets in order of their samples (np.maximum: the value only)
            best = ca.fmax(best, fk)
        half = half * 2.0 / (points - 1)
    return best


def _one_hot(index, n: int) -> list:
    """``[index == b for b in range(n)]`` for an SX integer ``index``."""
    return [index == b for b in range(n)]


def _pick(hot, values):
    """``values[index]`` from :func:`_one_hot` (exact: one term is nonzero)."""
    out = ca.if_else(hot[0], values[0], 0.0)
    for h, x in zip(hot[1:], values[1:]):
        out = out + ca.if_else(h, x, 0.0)
    return out


def _axis(h_open, soft, knuckles, samples: int, slots: int):
    """``(S_axis, overflow)``: :func:`~cagegrasp.kinematics.soft_sound.axis_certificate`
    unrolled for one pose (module docstring)."""
    ops = CA_VALUE
    lin = np.linspace(0.0, 1.0, samples)
    assert np.array_equal(lin, np.arange(samples) / (samples - 1))      # dyadic: exact indices
    dist = _inlined(lambda z, r, d: axis_distances(z, r, d, ops), soft, knuckles)
    labels, mins = [], []
    for t in lin:
        ds = dist(float(t) * h_open)
        lv, lab = ds[0], ca.SX(0)
        for b in range(1, len(ds)):  # np.argmin: the first minimum (as _argmax)
            lab = ca.fmax(lab, ca.if_else(ds[b] < lv, float(b), 0.0))
            lv = ca.fmin(lv, ds[b])
        labels.append(lab)
        mins.append(lv)
    nb = len(ds)
    value, top = mins[0], mins[-1]
    value = ca.if_else(top > value, top, value)
    change = [labels[i] != labels[i + 1] for i in range(samples - 1)]
    count, before = ca.SX(0), []
    for c in change:
        before.append(count)
        count = count + c
    # each change packed into one exact integer: its index, the labels before and after
    base_a = 2 ** math.ceil(math.log2(samples))
    base_b = 2 ** math.ceil(math.log2(base_a * nb))
    codes = [float(i) + base_a * labels[i] + base_b * labels[i + 1] for i in range(samples - 1)]
    best = -ca.inf
    for k in range(slots):
        code = ca.SX(0)
        for i, c in enumerate(change):  # the k-th change (exact: one term is nonzero)
            code = code + ca.if_else(ca.logic_and(c, before[i] == k), codes[i], 0.0)
        b = ca.floor(code / base_b)           # exact: powers of two, small integers
        rest = code - base_b * b
        a = ca.floor(rest / base_a)
        idx = rest - base_a * a
        ha, hb = _one_hot(a, nb), _one_hot(b, nb)

        def diff(z, ha=ha, hb=hb):
            ds = dist(z)
            return _pick(ha, ds), _pick(hb, ds)

        lo = (idx / (samples - 1)) * h_open            # lin[i] * h_open, exactly
        hi = ((idx + 1.0) / (samples - 1)) * h_open
        da, db = diff(lo)
        f_lo = da - db
        da, db = diff(hi)
        f_hi = da - db
        z_best = ca.if_else(ca.fabs(f_lo) <= ca.fabs(f_hi), lo, hi)
        f_best = ca.fmin(ca.fabs(f_lo), ca.fabs(f_hi))
        for _ in range(CROSSING_STEPS):  # regula falsi, Illinois variant, as the numpy path
            den = f_hi - f_lo
            t = ca.if_else(ca.fabs(den) > FALSI_DEN_EPS,
                           f_lo / ca.if_else(den == 0.0, 1.0, den), -0.5)
            mid = lo - ca.fmin(ca.fmax(t, -1.0), 0.0) * (hi - lo)
            da, db = diff(mid)
            f_m = da - db
            better = ca.fabs(f_m) < f_best
            z_best = ca.if_else(better, mid, z_best)
            f_best = ca.fmin(f_best, ca.fabs(f_m))
            left = f_m * f_lo > 0.0
            f_hi, f_lo = ca.if_else(left, 0.5 * f_hi, f_m), ca.if_else(left, f_m, 0.5 * f_lo)
            lo, hi = ca.if_else(left, mid, lo), ca.if_else(left, hi, mid)
        da, db = diff(z_best)
        best = ca.if_else(count > k, ca.fmax(best, ca.fmax(da, db)), best)
    value = ca.fmax(value, best)   # np.maximum (no NaN here)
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
        los = [geo.rect_r_lo(rc, h, CA_VALUE) for rc in soft]
        room, Dp, ap = geo.soft_room_at(h, soft, CA_VALUE, los)
        take = ca.logic_and(tied, ca.logic_or(
            room > best_room + TIE_TOL,
            ca.logic_and(ca.fabs(room - best_room) <= TIE_TOL, h < h_star)))
        best_room = ca.if_else(take, room, best_room)
        h_star, D, a = ca.if_else(take, h, h_star), ca.if_else(take, Dp, D), ca.if_else(take, ap, a)
    r_eff = ht + (1.0 - ms) * foam
    eff = tuple(rect(rc, ca.fmax(ht, r_eff)) for rc in parts.soft_axes)
    min_gap = geo.min_gap(rigid, knuckles, sc.link_width, CA_VALUE)
    min_z = palm_low(rigid, knuckles, soft, CA_VALUE)
    R_fit = _fit(h_open, eff, knuckles, **FIT_FAST)
    S_axis, overflow = _axis(h_open, soft, knuckles, CHAIN_SAMPLES, slots)
    out = ca.vertcat(SQRT3 * r_tip, L, D, a, R_fit, S_axis, r_tip, min_gap, min_z, overflow)
    # CasADi's common subexpression elimination: the fit and the axis share their heights'
    # knuckle distances and the rectangles' along-axis terms (exact: each shared value is
    # the same operation on the same operands); about 20 % fewer instructions
    return ca.Function("pose_quantities", [q, d, x], [ca.cse(out)])


def pose_function(design: HandDesign, slots: int = CROSSING_SLOTS) -> ca.Function:
    """``f(q[2] rad, d, x) -> OUTPUTS``, built once per hand structure (module docstring).

    ``x = (foam mm, max_strain, [beta2 > 0], side mask of the pose's region (6 x 0/1))``.
    """
    return _build(*template_key(design), slots)


@dataclass(frozen=True)
class MarginRow:
    """The quantities of ONE pose that its margins read (floats, mm): the fields of
    :func:`~cagegrasp.optimize.optimizer.all_margins_of`'s quantities, as floats.
    (Not :class:`cagegrasp.kinematics.quantities.PoseQuantities`, the reference path's
    validated pose.)"""

    d_tip: float
    L: float
    D: float
    a: float
    R_fit: float
    S_axis: float
    cut_clear: float
    applicable: bool
    collision_free: bool

    @classmethod
    def at(cls, q: FastQuantities, j: int) -> "MarginRow":
        """Pose ``j`` of :func:`~cagegrasp.optimize.evaluate.fast_quantities`' arrays."""
        pick = lambda f: np.ravel(getattr(q, f))[j]  # noqa: E731
        return cls(*(float(pick(f)) for f in ("d_tip", "L", "D", "a", "R_fit", "S_axis",
                                              "cut_clear")),
                   bool(pick("applicable")), bool(pick("collision_free")))


class _Buffer:
    """One thread's CasADi evaluation buffer of the Function, with its argument arrays."""

    def __init__(self, fn: ca.Function, dv: np.ndarray):
        self.q, self.d = np.zeros(2), np.array(dv, float)
        self.x, self.out = np.zeros(3 + len(POINT_NAMES)), np.zeros(len(OUTPUTS))
        self.buf, self.run = fn.buffer()
        for i, arr in enumerate((self.q, self.d, self.x)):
            self.buf.set_arg(i, memoryview(arr))
        self.buf.set_res(0, memoryview(self.out))


class PoseEvaluator:
    """The compiled one-pose evaluation of a design (:func:`pose_function` at its ``d``).

    Thread-safe: each thread evaluates in its own CasADi buffer (CasADi's
    ``Function.buffer``, the low-overhead call), so a call converts no array.
    """

    def __init__(self, design: HandDesign):
        self.design = design
        self.fn = pose_function(design)
        self.dv = design_vector(design)
        self._local = threading.local()

    def __call__(self, q1_deg: float, q2_deg: float, foam: float,
                 max_strain: float) -> MarginRow | None:
        """The margin quantities of one pose (deg, mm) by ONE evaluation of the Function.

        ``None`` when the pose's on-axis envelope has more label changes than the
        Function's slots (the caller then uses ``fast_quantities``).
        """
        b = getattr(self._local, "buffer", None)
        if b is None:
            b = self._local.buffer = _Buffer(self.fn, self.dv)
        q1, q2 = float(q1_deg), float(q2_deg)
        top = q1 + q2 > 0.0
        b.q[0], b.q[1] = deg_to_rad(q1), deg_to_rad(q2)
        b.x[0], b.x[1], b.x[2] = foam, max_strain, top
        b.x[3:] = SIDE_MASK[4 * (q1 >= 0.0) + 2 * (q2 >= 0.0) + top]
        b.run()
        v = b.out.tolist()
        if v[9] != 0.0:
            return None
        return MarginRow(v[0], v[1], v[2], v[3], v[4], v[5], -math.inf,
                         bool(in_domain(q1, q2)), bool(collision_free(v[6], v[7], v[8])))
