"""The paper's quantities from the hand's parts in one finger's flexion plane.

Written once, backend-neutral: every function takes an
``ops`` backend from :mod:`cagegrasp.kinematics.backend`, ``NP`` (numpy,
vectorised over any number of poses) or ``CA`` (CasADi ``SX``), and never
branches on data, so the numeric path and the symbolic path run the same lines.
The fit sphere (``R_fit``) is in :mod:`cagegrasp.kinematics.fit`.

A finger's parts, cut by its flexion plane ``(r, z)`` (docs/geometry.md sections 1-3):

* :class:`Rect`: a link's cuboid, its soft cylinder or its effective rigid body,
  the rectangle ``{c + s a + t n : |s| <= hs, |t| <= ht}`` with the link axis
  ``a = (-sin beta, cos beta)`` and the outward normal ``n = (cos beta, sin beta)``.
  Because every cuboid and cylinder is a flexion-plane rectangle extruded (or
  revolved) about the link axis, its section by ``z = h`` has its innermost
  point in the flexion plane; so every quantity reduces to these rectangles.
* :class:`Disc`: a knuckle, a cylinder coaxial with a joint axis (along ``e_t``).

Exact maxima over heights. ``r_in(h)`` (the innermost ``r`` of the rigid section
at height ``h``) is the lower envelope of the rectangles' edges (linear in ``h``)
and the knuckles' inner arcs (convex in ``h``). Between two consecutive heights
of the finite set returned by :func:`rigid_candidate_heights` one piece is
active and it is linear or convex, so ``gap = sqrt(3) r_in - w/2`` reaches its
maximum over ``[0, h_open]`` at one of the candidates: corner heights, knuckle
tops and bottoms, edge-edge and edge-arc crossings, the interval's ends.
The candidate set is a superset (it includes heights where no maximum can be);
that is harmless, each candidate is evaluated exactly.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Sequence

import casadi as ca
import numpy as np

from cagegrasp.kinematics.backend import BIG, CA, NP, float_rows  # noqa: F401  (NP: re-exported)
from cagegrasp.tolerances import DISC_EPS_MM2, SECTION_EPS, TIE_TOL  # noqa: F401  (TIE_TOL: re-exported)

if TYPE_CHECKING:
    from cagegrasp.kinematics.backend import Ops, Value

SQRT3 = math.sqrt(3.0)


@dataclass(frozen=True)
class Rect:
    """A rectangle of the flexion plane (mm): centre, unit axis ``a``, unit normal ``n``.

    ``hs`` is the half length along ``a``, ``ht`` the half thickness along ``n``.
    Every field may be a float, a numpy array (one entry per pose) or a CasADi
    expression.
    """

    cr: Any
    cz: Any
    ar: Any
    az: Any
    nr: Any
    nz: Any
    hs: Any
    ht: Any

    def with_half_thickness(self, ht: Value) -> "Rect":
        """The same rectangle with another half thickness (a soft or effective body)."""
        return Rect(self.cr, self.cz, self.ar, self.az, self.nr, self.nz, self.hs, ht)

    @functools.cached_property
    def corners_(self) -> list[tuple[Any, Any]]:
        return self._corners()

    def corners(self) -> list[tuple[Any, Any]]:
        """The four corners in cyclic order: (-,-), (+,-), (+,+), (-,+) in (s, t)."""
        return self.corners_

    def _corners(self) -> list[tuple[Any, Any]]:
        if all(isinstance(v, (np.ndarray, float)) for v in (self.cr, self.cz, self.ar, self.az,
                                                             self.nr, self.nz, self.hs, self.ht)):
            return self._numeric_corners()
        out = []
        for ss, tt in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            out.append((self.cr + ss * self.hs * self.ar + tt * self.ht * self.nr,
                        self.cz + ss * self.hs * self.az + tt * self.ht * self.nz))
        return out

    def _numeric_corners(self) -> list[tuple[Any, Any]]:
        """:meth:`_corners` on numbers and numpy arrays, the same values bit for bit, in 16
        operations instead of 48: ``(s hs) a_r = s (hs a_r)`` exactly for ``s = +-1`` (a
        sign change is exact) and ``x + (-y)`` is ``x - y``, so each coordinate
        ``(c + (s hs) a) + (t ht) n`` is ``(c +- hs a) +- ht n`` from the two products."""
        sa_r, sa_z = self.hs * self.ar, self.hs * self.az
        tn_r, tn_z = self.ht * self.nr, self.ht * self.nz
        lo_r, hi_r = self.cr - sa_r, self.cr + sa_r
        lo_z, hi_z = self.cz - sa_z, self.cz + sa_z
        return [(lo_r - tn_r, lo_z - tn_z), (hi_r - tn_r, hi_z - tn_z),
                (hi_r + tn_r, hi_z + tn_z), (lo_r + tn_r, lo_z + tn_z)]

    def edges(self) -> list[tuple[tuple[Any, Any], tuple[Any, Any]]]:
        """The four edges: inner face, top (``s = +hs``), outer face, bottom."""
        c = self.corners()
        return [(c[k], c[(k + 1) % 4]) for k in range(4)]

    def inner_edges(self) -> list[tuple[tuple[Any, Any], tuple[Any, Any]]]:
        """The edges that can bound the section on the axis side: all but the outer face.

        For ``|beta| < 90 deg`` the outer normal has ``n_r = cos beta > 0``, so the
        innermost corner is an inner-face corner and the section's innermost point
        lies on the inner face, the top or the bottom edge, never on the outer face.
        """
        e = self.edges()
        return [e[0], e[1], e[3]]

    def axis_r_at(self, h: Value, ops: Ops) -> Value:
        """``rho(h)``: the radial position of the axis line at height ``h`` (mm)."""
        slope, _ = ops.safe_div(self.ar, self.az)
        return self.cr + (h - self.cz) * slope


@dataclass(frozen=True)
class Disc:
    """A disc of the flexion plane (mm): a knuckle's section."""

    cr: Any
    cz: Any
    radius: Any


# ------------------------------------------------------------------ sections
def _edge_r_at(edge, h, ops):
    """``r`` where the edge meets ``z = h``, or BIG where it does not (horizontal: BIG)."""
    (r0, z0), (r1, z1) = edge
    t, ok = ops.safe_div(h - z0, z1 - z0)
    inside = ops.fmin(z0, z1) - SECTION_EPS <= h
    inside2 = h <= ops.fmax(z0, z1) + SECTION_EPS
    t = ops.fmin(ops.fmax(t, 0.0), 1.0)
    val = r0 + t * (r1 - r0)
    return ops.where(ok, ops.where(inside, ops.where(inside2, val, BIG), BIG), BIG)


def rect_r_lo(rect: Rect, h: Value, ops: Ops) -> Value:
    """Innermost ``r`` of the rectangle's section by ``z = h``; BIG if not cut."""
    out = BIG
    for e in rect.edges():
        out = ops.fmin(out, _edge_r_at(e, h, ops))
    return out


#: per rectangle, the corner that ends each of its edges (:meth:`Rect.edges`' order)
_EDGE_END = (1, 2, 3, 0)


def rects_r_lo(rects: Sequence[Rect], h: Value) -> list:
    """``[rect_r_lo(rc, h, NP) for rc in rects]`` on the numpy path, the same numbers.

    :func:`_edge_r_at` is evaluated once on every rectangle's edges stacked on a leading
    axis (elementwise, so each edge's values are those of its own call), then each
    rectangle's four are reduced in :func:`rect_r_lo`'s order (``fmin`` from ``BIG``,
    edge by edge): a fixed number of numpy operations whatever the number of rectangles.
    Where the corners are not all float arrays of one length (numbers, other shapes) it is
    :func:`rect_r_lo` itself (the parts are float64: a float32 array among them would be
    computed in float64 here).
    """
    rz = float_rows([v for rc in rects for c in rc.corners() for v in c])
    if rz is None:
        return [rect_r_lo(rc, h, NP) for rc in rects]
    h = np.asarray(h, dtype=float)
    k, n = 4 * len(rects), rz.shape[1]
    rz = rz.reshape((k, 2) + (1,) * max(h.ndim - 1, 0) + (n,))
    r0, z0 = rz[:, 0], rz[:, 1]
    nxt = [4 * (i // 4) + _EDGE_END[i % 4] for i in range(k)]
    v = _edge_r_at(((r0, z0), (r0[nxt], z0[nxt])), h, NP)
    out = []
    for i in range(0, k, 4):
        lo = BIG
        for e in range(i, i + 4):
            lo = np.minimum(lo, v[e])
        out.append(lo)
    return out


def rect_r_hi(rect: Rect, h: Value, ops: Ops) -> Value:
    """Outermost ``r`` of the rectangle's section by ``z = h``; -BIG if not cut."""
    out = -BIG
    for e in rect.edges():
        r = _edge_r_at(e, h, ops)
        out = ops.fmax(out, ops.where(r < BIG, r, -BIG))
    return out


def disc_r_lo(disc: Disc, h: Value, ops: Ops) -> Value:
    """Innermost ``r`` of the disc's section by ``z = h``: ``cr - sqrt(rho^2 - (h-cz)^2)``."""
    d2 = disc.radius ** 2 - (h - disc.cz) ** 2
    return ops.where(d2 >= -DISC_EPS_MM2, disc.cr - ops.sqrt(d2), BIG)


def disc_r_hi(disc: Disc, h: Value, ops: Ops) -> Value:
    """Outermost ``r`` of the disc's section by ``z = h``; -BIG if not cut."""
    d2 = disc.radius ** 2 - (h - disc.cz) ** 2
    return ops.where(d2 >= -DISC_EPS_MM2, disc.cr + ops.sqrt(d2), -BIG)


def r_in(h: Value, rects: Sequence[Rect], discs: Sequence[Disc], ops: Ops,
         los: Sequence[Value] | None = None) -> Value:
    """``r_in(h)``: the innermost ``r`` of the union's section at height ``h`` (mm).

    ``los``: the rectangles' ``rect_r_lo`` at ``h`` if the caller has them; numpy computes
    them by :func:`rects_r_lo` (the same numbers).
    """
    if los is None:
        los = rects_r_lo(rects, h) if ops is NP else [rect_r_lo(rc, h, ops) for rc in rects]
    out = BIG
    for lo in los:
        out = ops.fmin(out, lo)
    for dc in discs:
        out = ops.fmin(out, disc_r_lo(dc, h, ops))
    return out


# ------------------------------------------------------------------ candidates
def _line_cross(e1, e2, ops):
    """Height where the lines through two edges have equal ``r`` (or NaN-free dummy)."""
    (r0, z0), (r1, z1) = e1
    (p0, w0), (p1, w1) = e2
    k1, ok1 = ops.safe_div(r1 - r0, z1 - z0)
    k2, ok2 = ops.safe_div(p1 - p0, w1 - w0)
    h, ok = ops.safe_div(p0 - r0 + z0 * k1 - w0 * k2, k1 - k2)
    return ops.where(ok, ops.where(ok1, ops.where(ok2, h, -BIG), -BIG), -BIG)


def _line_arc_cross(edge, disc: Disc, ops):
    """The (up to two) heights where an edge's line meets a disc's circle."""
    (r0, z0), (r1, z1) = edge
    k, ok = ops.safe_div(r1 - r0, z1 - z0)
    # r(h) = r0 + k (h - z0);  (r(h) - cr)^2 + (h - cz)^2 = rho^2
    b0 = r0 - k * z0 - disc.cr
    qa = k * k + 1.0
    qb = 2.0 * (k * b0 - disc.cz)
    qc = b0 * b0 + disc.cz ** 2 - disc.radius ** 2
    disc_ = qb * qb - 4.0 * qa * qc
    sq = ops.sqrt(disc_)
    good = ops.where(ok, disc_ >= 0.0, 0.0 > 1.0) if ops.name == "casadi" else (ok & (disc_ >= 0.0))
    return [ops.where(good, (-qb + s * sq) / (2.0 * qa), -BIG) for s in (-1.0, 1.0)]


def _arc_arc_cross(d1: Disc, d2: Disc, ops):
    """Heights of the (up to two) intersection points of two circles."""
    dr, dz = d2.cr - d1.cr, d2.cz - d1.cz
    dd = dr * dr + dz * dz
    inv, ok = ops.safe_div(1.0, dd)
    aa = 0.5 * (d1.radius ** 2 - d2.radius ** 2 + dd) * inv  # along-centre fraction
    hh2 = d1.radius ** 2 * inv - aa * aa
    hh = ops.sqrt(hh2)
    zm = d1.cz + aa * dz
    out = []
    for s in (-1.0, 1.0):
        z = zm + s * hh * dr
        out.append(ops.where(ok, ops.where(hh2 >= 0.0, z, -BIG), -BIG))
    return out


def rigid_candidate_heights(rects: Sequence[Rect], discs: Sequence[Disc], h_open: Value,
                            ops: Ops) -> list:
    """Finite candidate heights for ``max gap(h)`` over ``[0, h_open]`` (module docstring).

    Crossings are taken between the edges of :meth:`Rect.inner_edges`, which is
    exact wherever every ``|beta| < 90 deg`` (a superset of the domain of the
    sufficient condition, ``|beta| <= 80 deg``).
    """
    hs: list = [0.0 * h_open, h_open]
    for rc in rects:
        hs += [z for _, z in rc.corners()]
    for dc in discs:
        hs += [dc.cz - dc.radius, dc.cz + dc.radius]
    hs += _edge_crossings(rects, ops)
    pairs = [(e, dc) for rc in rects for e in rc.inner_edges() for dc in discs]
    if pairs:  # each pair's two roots in turn, in the pairs' order
        r0, z0, r1, z1, cr, cz, rad = _stacked(
            [[e[end][c] for e, _ in pairs] for end in (0, 1) for c in (0, 1)]
            + [[getattr(dc, k) for _, dc in pairs] for k in ("cr", "cz", "radius")], ops)
        lo, hi = (_rows(v, len(pairs)) for v in _line_arc_cross(((r0, z0), (r1, z1)), Disc(cr, cz, rad), ops))
        hs += [h for pair in zip(lo, hi) for h in pair]
    for d1, d2 in itertools.combinations(discs, 2):
        hs += _arc_arc_cross(d1, d2, ops)
    return hs


def _edge_crossings(rects: Sequence[Rect], ops: Ops) -> list:
    """:func:`_line_cross` of every pair of inner edges of two different rectangles.

    In the order of the pairs of rectangles, then of their edges; computed once on
    the stacked edges (elementwise, so each value is that of its own pair's call).
    """
    pairs = [(e1, e2) for r1, r2 in itertools.combinations(rects, 2)
             for e1 in r1.inner_edges() for e2 in r2.inner_edges()]
    if not pairs:
        return []
    r0, z0, r1, z1, p0, w0, p1, w1 = _stacked(
        [[pair[side][end][c] for pair in pairs] for side in (0, 1) for end in (0, 1) for c in (0, 1)], ops)
    return _rows(_line_cross(((r0, z0), (r1, z1)), ((p0, w0), (p1, w1)), ops), len(pairs))


def _stacked(columns: Sequence[Sequence], ops: Ops) -> list:
    """Lists of per-item values, each stacked along the items' axis, all in one call.

    One call, so that every list is broadcast to the same shape: numpy
    ``(items, poses)``, or ``(items,)`` where every value is a number; CasADi a
    column. Each result is then used elementwise, so item ``i``'s values are those
    its own computation would give.
    """
    n = len(columns[0])
    block = ops.stack([v for col in columns for v in col])
    return [block[i * n:(i + 1) * n] for i in range(len(columns))]


def _rows(stacked, n: int) -> list:
    """The ``n`` per-item values of a stacked result (numpy rows, CasADi elements)."""
    return [stacked[i] for i in range(n)]


def soft_candidate_heights(soft: Sequence[Rect], ops: Ops) -> list:
    """Heights where the soft room (the soft rectangles' lower envelope) can peak."""
    hs: list = []
    for rc in soft:
        hs += [z for _, z in rc.corners()]
    return hs + _edge_crossings(soft, ops)


# ------------------------------------------------------------------ quantities
def tip_opening(link2: Rect, ops: Ops) -> tuple[Value, Value]:
    """``(r_tip, h_open)``: the corner of link 2's cuboid nearest the hand axis.

    Ties (a vertical link 2) go to the lowest such corner: the smaller
    ``h_open`` is the conservative one for the fit radius, and it leaves ``L``
    unchanged (the gap along a vertical link is constant).
    """
    corners = link2.corners()
    best_r, best_z = corners[0]
    for r, z in corners[1:]:
        better = (r < best_r - SECTION_EPS)
        tie = ops.fabs(r - best_r) <= SECTION_EPS
        lower = z < best_z
        if ops.name == "casadi":
            take = ca.logic_or(better, ca.logic_and(tie, lower))
        else:
            take = better | (tie & lower)
        best_r = ops.where(take, r, best_r)
        best_z = ops.where(take, z, best_z)
    return best_r, best_z


def gap(h: Value, rects: Sequence[Rect], discs: Sequence[Disc], width: Value, ops: Ops,
        los: Sequence[Value] | None = None) -> Value:
    """``gap(h) = sqrt(3) r_in(h) - width/2`` (mm): distance between adjacent sections
    (``los``: as :func:`r_in`)."""
    return SQRT3 * r_in(h, rects, discs, ops, los) - 0.5 * width


def min_inner_radius(rects: Sequence[Rect], discs: Sequence[Disc], ops: Ops) -> Value:
    """``min_h r_in(h)`` over the whole finger: its innermost corner or knuckle point."""
    out = BIG
    for rc in rects:
        for r, _ in rc.corners():
            out = ops.fmin(out, r)
    for dc in discs:
        out = ops.fmin(out, dc.cr - dc.radius)
    return out


def min_gap(rigid: Sequence[Rect], knuckles: Sequence[Disc], width: Value, ops: Ops) -> Value:
    """The smallest ``gap(h)`` over the finger's whole height (mm): the collision check of
    adjacent fingers, ``sqrt(3) min_h r_in(h) - width/2``."""
    return SQRT3 * min_inner_radius(rigid, knuckles, ops) - 0.5 * width


def min_height(rects: Sequence[Rect], discs: Sequence[Disc], ops: Ops) -> Value:
    """The lowest point of the given parts (mm): below 0 they pass through the palm."""
    out = BIG
    for rc in rects:
        for _, z in rc.corners():
            out = ops.fmin(out, z)
    for dc in discs:
        out = ops.fmin(out, dc.cz - dc.radius)
    return out


def soft_room_at(h: Value, soft: Sequence[Rect], ops: Ops,
                 los: Sequence[Value] | None = None) -> tuple[Value, Value, Value]:
    """``(room, D, a)`` at height ``h`` from the soft rectangles cut by ``z = h``.

    ``room = min_k (D_k / sqrt(3) - a_k) = min_k r_lo_k(h)``, the innermost point
    of the soft sections; ``D = sqrt(3) rho(h)`` and ``a = rho(h) - r_lo(h)`` of
    the link that bounds it (the truncated section near an end cap gives the
    smaller ``a`` automatically). BIG where no soft part is cut. ``los``: the
    sections' ``r_lo`` if the caller already has them (the fast path); numpy computes them
    by :func:`rects_r_lo` (the same numbers).
    """
    if los is None:
        los = rects_r_lo(soft, h) if ops is NP else [rect_r_lo(rc, h, ops) for rc in soft]
    room, D, a = BIG, BIG, 0.0 * h
    for k, rc in enumerate(soft):
        lo = los[k]
        rho = rc.axis_r_at(h, ops)
        take = lo < room
        D = ops.where(take, SQRT3 * rho, D)
        a = ops.where(take, rho - lo, a)
        room = ops.where(take, lo, room)
    return room, D, a


@dataclass(frozen=True)
class Quantities:
    """The paper's quantities at one pose (mm); arrays over poses on the numpy path."""

    d_tip: Any
    h_open: Any
    L: Any
    h_star: Any
    D: Any
    a: Any
    r_tip: Any
    min_gap: Any


def quantities(rigid: Sequence[Rect], knuckles: Sequence[Disc], soft: Sequence[Rect],
               width: Value, ops: Ops) -> Quantities:
    """All quantities of docs/geometry.md section 3 but ``R_fit``.

    The candidate heights are stacked into one vector per pose (numpy: an array
    ``(candidates, poses)``; CasADi: a column), and every section function is
    evaluated on the stack at once.

    * ``L = max gap(h)`` over the rigid candidates in ``[0, h_open]``;
    * ``h_star``: among all candidates (rigid and soft) where ``gap >= L - TIE_TOL``,
      the one with the largest soft room; ties go to the lowest height;
    * ``D``, ``a``: of the soft part that bounds the room at ``h_star``.

    Args:
        rigid: the three cuboids (link 0, 1, 2) of one finger.
        knuckles: the knuckle discs of that finger.
        soft: the three soft rectangles (half thickness ``r_soft``).
        width: the link width (mm).
        ops: :data:`NP` or :data:`CA`.
    """
    r_tip, h_open = tip_opening(rigid[2], ops)
    rigid_h = rigid_candidate_heights(rigid, knuckles, h_open, ops)
    H = ops.stack(rigid_h + soft_candidate_heights(soft, ops))
    rigid_lo = soft_lo = None
    if ops is NP:  # every rectangle's r_lo at the candidates in one evaluation
        los = rects_r_lo(list(rigid) + list(soft), H)
        rigid_lo, soft_lo = los[:len(rigid)], los[len(rigid):]
    g = ops.where(_in_interval(H, h_open, ops), gap(H, rigid, knuckles, width, ops, rigid_lo), -BIG)
    L = ops.max0(g[:len(rigid_h)])  # the rigid candidates come first
    room, _, _ = soft_room_at(H, soft, ops, soft_lo)
    score = ops.where(g >= L - TIE_TOL, room, -BIG)
    best_room = ops.max0(score)
    h_star = ops.min0(ops.where(score >= best_room - TIE_TOL, H, BIG))
    _, D, a = soft_room_at(h_star, soft, ops)
    return Quantities(SQRT3 * r_tip, h_open, L, h_star, D, a, r_tip,
                      min_gap(list(rigid), list(knuckles), width, ops))


def _in_interval(h, h_open, ops):
    lo = h >= -SECTION_EPS
    hi = h <= h_open + SECTION_EPS
    return ca.logic_and(lo, hi) if ops.name == "casadi" else (lo & hi)
