"""Exact signed distance fields of the hand's bodies and of disc robots (mm).

A *field* is evaluated on the nodes of a grid given by its coordinate axes
``axes = (x, y, z)`` (or ``(x, y)`` in 2-D): 1-D arrays in mm that broadcast to
the grid's shape. Everything is vectorised numpy, in float32 (the default; the
rounding error, below 1e-3 mm for coordinates up to a few hundred mm, is added
to every error bound by the callers, see :data:`FP_SLACK`) or float64.

Primitives, each with its exact signed distance (negative inside):

* box: centre ``c``, rotation ``R`` (columns = the box's axes in the world),
  half extents ``e``: with ``u = R^T (p - c)`` and ``q = |u| - e``,
  ``sd = |max(q, 0)| + min(max_i q_i, 0)``;
* finite cylinder: centre ``c``, rotation ``R`` whose third column is the axis,
  radius ``rho``, half length ``l``: ``q = (sqrt(u_0^2 + u_1^2) - rho, |u_2| - l)``,
  ``sd = |max(q, 0)| + min(max(q), 0)`` (the radial distance is taken from the two
  transverse coordinates, not from ``|d|^2 - u_2^2``, which would cancel in float32);
* disc (2-D): ``|p - c| - r``; the palm plate is a cylinder of axis ``z``.

A body set is a union; its field is the minimum of the members' signed
distances. Outside the union this is exactly the distance to the union, which
is all the checker uses (it compares the field with positive radii), and the
minimum of 1-Lipschitz functions is 1-Lipschitz everywhere, which is what the
error bounds of :mod:`cagegrasp.kinematics.exact.escape` rest on.

:func:`hand_bodies` builds the three body sets of docs/geometry.md section 2 for
a pose from the Pinocchio collision model (all three fingers and the palm). The
model is in metres; the placements and sizes are converted to millimetres once,
in :func:`_objects_mm`, and nothing downstream sees metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from cagegrasp.design.hand import HandDesign
from cagegrasp.kinematics.exact.grid import bounding_box
from cagegrasp.kinematics.hand_model import hand_model
from cagegrasp.tolerances import FP_SLACK
from cagegrasp.units import M_TO_MM, deg_to_rad

BLOCK = 24  #: grid nodes per axis in one block of the evaluation of small grids
POINT_RUN = 64  #: consecutive points culled together by :meth:`BodySet.argmax_points`
TILED_MIN = 20_000  #: grids of at least this many nodes are evaluated by tiles
TILE = 8  #: grid nodes per axis in one tile of :meth:`BodySet.evaluate` (for culling)
TILE_BATCH = 128  #: tiles evaluated in one call (bounds the temporaries: 65,536 nodes)
#: A primitive at least this far (mm) from every node of a tile has a term above half of
#: it at each node (the largest term is at least the distance over sqrt(3)), far above the
#: float32 rounding of a term at coordinates up to a few hundred mm (1e-4 mm): the
#: computed term is positive (``outside`` of :meth:`Primitive.signed_distance`).
OUTSIDE_MARGIN = 4.0 * FP_SLACK["float32"]
MAX_BLOCK = 12  #: grid nodes per axis of the blocks of :meth:`BodySet.max_at_nodes`
MEMBERS_AT_ONCE = 32_768  #: member-nodes a block evaluates in one :meth:`BodySet._members` call (else one per member)
ROTATION_ZERO = 1e-12  #: a rotation entry this small is skipped (< 1e-9 mm)  # tol-ok: a rounding zero


@dataclass(frozen=True)
class Primitive:
    """A box or finite cylinder (mm).

    Attributes:
        kind: ``"box"`` or ``"cylinder"``.
        centre: (3,) centre.
        rotation: (3, 3) rotation; columns are the local axes in the world (a
            cylinder's axis is the third column).
        half: (3,) half extents for a box; ``(rho, rho, l)`` for a cylinder.
        role: a label (``"link"``, ``"knuckle"``, ``"palm"``, ``"effective"``, ``"soft"``).
    """

    kind: str
    centre: np.ndarray
    rotation: np.ndarray
    half: np.ndarray
    role: str = ""

    @property
    def bounding_radius(self) -> float:
        """Radius of a sphere about ``centre`` that contains the primitive."""
        if self.kind == "box":
            return float(np.linalg.norm(self.half))
        return float(math.hypot(self.half[0], self.half[2]))

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounding box (lower, upper corner), exact for both kinds."""
        R = self.rotation
        if self.kind == "box":
            ext = np.abs(R) @ self.half
        else:
            a = R[:, 2]
            ext = np.abs(a) * self.half[2] + self.half[0] * np.sqrt(np.maximum(0.0, 1.0 - a * a))
        return self.centre - ext, self.centre + ext

    def horizontal_radius(self) -> float:
        """An upper bound of ``sqrt(x^2 + y^2)`` over the primitive (mm).

        Exact for a box (its corners); for a cylinder, ``|c_xy| + rho`` over the
        centres ``c`` of its two end discs (a disc's horizontal shadow lies within
        ``rho`` of its centre's).
        """
        R, c = self.rotation, self.centre
        if self.kind == "box":
            signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
            corners = c + (signs * self.half) @ R.T
            return float(np.max(np.hypot(corners[:, 0], corners[:, 1])))
        ends = [c + s * self.half[2] * R[:, 2] for s in (-1.0, 1.0)]
        return max(math.hypot(e[0], e[1]) for e in ends) + float(self.half[0])

    def signed_distance(self, coords: Sequence[np.ndarray], dtype: type = np.float32,
                        outside: bool = False) -> np.ndarray:
        """Exact signed distance at broadcast coordinates ``coords`` (mm).

        The operations and their order are those of the formulas above; results
        are written in place wherever an operand already has the full broadcast
        shape (the values are the same, the temporaries fewer).

        ``outside``: the caller knows that some computed term ``q_i`` is positive at
        every node (the primitive lies farther than float32 rounding, see
        :data:`OUTSIDE_MARGIN`). Then ``min(max_i q_i, 0) = 0`` and ``sqrt(s) + 0 =
        sqrt(s)`` (``s >= 0``): the inner term is not computed, the values are the
        same bit for bit.
        """
        d = [np.asarray(x, dtype) - dtype(c) for x, c in zip(coords, self.centre)]
        full = np.broadcast_shapes(*(x.shape for x in d))
        _add = lambda a, b: np.add(a, b, out=a) if a.shape == full else a + b  # noqa: E731
        _max = lambda a, b: np.maximum(a, b, out=a) if a.shape == full else np.maximum(a, b)  # noqa: E731
        u = []
        for i in range(3):
            acc = None
            for j in range(3):
                rji = self.rotation[j, i]
                if abs(rji) > ROTATION_ZERO:  # a rounding zero of a rotation, skipped
                    acc = dtype(rji) * d[j] if acc is None else _add(acc, dtype(rji) * d[j])
            u.append(acc)  # a rotation's column is never all zero
        if self.kind == "box":
            q = [np.subtract(np.abs(u[i], out=u[i]), dtype(self.half[i]), out=u[i]) for i in range(3)]
        else:
            radial = _add(u[0] * u[0], u[1] * u[1])
            q = [np.subtract(np.sqrt(radial, out=radial), dtype(self.half[0]), out=radial),
                 np.subtract(np.abs(u[2], out=u[2]), dtype(self.half[2]), out=u[2])]
        out2 = None
        for qi in q:
            pos = np.maximum(qi, dtype(0))
            pos *= pos
            out2 = pos if out2 is None else _add(out2, pos)
        if outside:
            return np.sqrt(out2, out=out2)
        inner = q[0]
        for qi in q[1:]:
            inner = _max(inner, qi)
        inner = np.minimum(inner, dtype(0), out=inner)
        return _add(np.sqrt(out2, out=out2), inner)


def box(centre: ArrayLike, rotation: ArrayLike, half: ArrayLike) -> Primitive:
    """A box: centre (3,), rotation (3, 3) with the box's axes as columns, half extents (3,)."""
    return Primitive("box", np.asarray(centre, float), np.asarray(rotation, float),
                     np.asarray(half, float), "box")


def cylinder(centre: ArrayLike, axis: ArrayLike, radius: float, half_length: float,
             role: str = "cylinder") -> Primitive:
    """A finite cylinder: centre, axis direction (3,), radius and half length (mm)."""
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(a, helper)
    e1 /= np.linalg.norm(e1)
    R = np.stack([e1, np.cross(a, e1), a], axis=1)
    return Primitive("cylinder", np.asarray(centre, float), R,
                     np.array([radius, radius, half_length], float), role)


def palm_plate(radius: float, thickness: float) -> Primitive:
    """The palm: the cylinder of axis ``z`` filling ``z in [-thickness, 0]``, ``r <= radius``."""
    return cylinder([0.0, 0.0, -0.5 * thickness], [0.0, 0.0, 1.0], radius, 0.5 * thickness, "palm")


@dataclass(frozen=True)
class BodySet:
    """A union of primitives; its field is the minimum of their signed distances."""

    primitives: tuple[Primitive, ...]
    _centres: np.ndarray = field(init=False, repr=False, compare=False)
    _radii: np.ndarray = field(init=False, repr=False, compare=False)
    _rotations: np.ndarray = field(init=False, repr=False, compare=False)
    _halves: np.ndarray = field(init=False, repr=False, compare=False)
    _boxes: np.ndarray = field(init=False, repr=False, compare=False)
    _rotations_kept: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "_centres", np.array([p.centre for p in self.primitives]))
        object.__setattr__(self, "_radii", np.array([p.bounding_radius for p in self.primitives]))
        object.__setattr__(self, "_rotations", np.array([p.rotation for p in self.primitives]))
        object.__setattr__(self, "_halves", np.array([p.half for p in self.primitives]))
        object.__setattr__(self, "_boxes", np.array([p.kind == "box" for p in self.primitives]))
        # the rotations with the rounding zeros that signed_distance skips set to zero (_members)
        object.__setattr__(self, "_rotations_kept", np.where(np.abs(self._rotations) > ROTATION_ZERO,
                                                             self._rotations, 0.0))

    def distances_at(self, point: np.ndarray) -> np.ndarray:
        """Every member's signed distance at one point (3,) (mm, float64): the culling test."""
        return self.distances_at_many(np.asarray(point, float)[None, :])[0]

    def distances_at_many(self, points: np.ndarray) -> np.ndarray:
        """Every member's signed distance at points ``(p, 3)``: ``(p, members)`` (mm, float64).

        Used for bounds only (culling, laziness, search order), never as a field value:
        ``u = R^T (p - c)`` by one batched product per member, then the formulas of
        :class:`Primitive` (within float64 rounding of :meth:`Primitive.signed_distance`).
        """
        rel = np.asarray(points, float)[None, :, :] - self._centres[:, None, :]
        u = np.matmul(rel, self._rotations)  # u[n, p, i] = sum_j rel[n, p, j] R[n, j, i]
        half = self._halves[:, None, :]
        box = self._boxes[:, None]
        q = np.abs(u)
        q -= half
        q0 = np.where(box, q[..., 0], np.hypot(u[..., 0], u[..., 1]) - half[..., 0])
        q1 = np.where(box, q[..., 1], -np.inf)
        q2 = q[..., 2]
        inner = np.minimum(np.maximum(np.maximum(q0, q1), q2), 0.0)
        p0, p1, p2 = np.maximum(q0, 0.0), np.maximum(q1, 0.0), np.maximum(q2, 0.0)
        out = np.sqrt((p0 * p0 + p1 * p1) + p2 * p2)
        out += inner
        return np.ascontiguousarray(out.T)

    def __add__(self, other: "BodySet") -> "BodySet":
        return BodySet(self.primitives + other.primitives)

    def extent(self, exclude_roles: tuple[str, ...] = ("palm",)) -> tuple[float, float, float]:
        """``(r_max, z_min, z_max)``: largest horizontal radius and height range (mm).

        ``r_max`` bounds ``sqrt(x^2 + y^2)`` over every primitive not in
        ``exclude_roles`` (from the corners of their exact bounding boxes).
        """
        r_max, z_lo, z_hi = 0.0, math.inf, -math.inf
        for p in self.primitives:
            if p.role in exclude_roles:
                continue
            lo, hi = p.aabb()
            z_lo, z_hi = min(z_lo, lo[2]), max(z_hi, hi[2])
            r_max = max(r_max, p.horizontal_radius())
        return r_max, z_lo, z_hi

    def beyond(self, base: "BodySet") -> "BodySet | None":
        """The members of ``self`` that ``base`` lacks, if ``self`` is ``base + rest``, else None.

        Then ``field_self = min(field_base, field_rest)`` (a union's field is the
        minimum of its members'), so a field of ``base`` already evaluated is reused.
        """
        n = len(base.primitives)
        if n > len(self.primitives) or not all(a is b for a, b in zip(self.primitives, base.primitives)):
            return None
        return BodySet(self.primitives[n:])

    def evaluate(self, axes: Sequence[np.ndarray], dtype: type = np.float32) -> np.ndarray:
        """The field on the grid of ``axes`` (three 1-D arrays, mm), shape ``(nx, ny, nz)``.

        The grid is cut into tiles of at most TILE nodes per axis, as even as
        possible (:func:`tile_length`; the last ones padded with extrapolated
        nodes, dropped at the end), of centre ``m`` and
        half-diagonal ``rho``; a signed distance is 1-Lipschitz, so over a tile
        primitive ``i`` lies in ``[sd_i(m) - rho, sd_i(m) + rho]`` and the field is
        at most ``u = min_i sd_i(m) + rho``. A primitive with ``sd_i(m) - rho > u +
        2 FP_SLACK`` exceeds the field at every node of the tile by more than the
        float32 rounding of either value and is skipped there: the result is the
        same as without culling, node by node. Each primitive is evaluated once on
        all the tiles where it is kept (stacked, at most TILE_BATCH tiles a call),
        by the same operations on the same coordinates as one grid would be
        (:class:`Tiling`).
        """
        axes = [np.asarray(a, np.float64) for a in axes]
        if math.prod(len(a) for a in axes) < TILED_MIN:
            return self._evaluate_blocks(axes, np.dtype(dtype).type)
        return self.tiling(axes, dtype).values()

    def tiling(self, axes: Sequence[np.ndarray], dtype: type = np.float32) -> "Tiling | None":
        """The :class:`Tiling` of the grid of ``axes`` (None below TILED_MIN nodes: blocks)."""
        axes = [np.asarray(a, np.float64) for a in axes]
        if math.prod(len(a) for a in axes) < TILED_MIN:
            return None
        return Tiling(self, axes, np.dtype(dtype).type)

    def _evaluate_blocks(self, axes, dtype):
        """:meth:`evaluate` by blocks of BLOCK nodes per axis, one call per block and primitive.

        The same culling on larger blocks; fewer calls, so faster on small grids.
        """
        out = np.empty(tuple(len(a) for a in axes), dtype)
        ranges = [range(0, len(a), BLOCK) for a in axes]
        for i0 in ranges[0]:
            for j0 in ranges[1]:
                for k0 in ranges[2]:
                    sl = (slice(i0, i0 + BLOCK), slice(j0, j0 + BLOCK), slice(k0, k0 + BLOCK))
                    out[sl] = self._block([a[t] for a, t in zip(axes, sl)], dtype)
        return out

    def _block(self, sub, dtype, nodes: tuple[np.ndarray, ...] | None = None):
        """The field on the block of axes ``sub``, or at its nodes ``nodes`` (index arrays) only."""
        lo = np.array([s[0] for s in sub])
        hi = np.array([s[-1] for s in sub])
        mid, rad = 0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo))
        at_mid = self.distances_at(mid)
        slack = 2.0 * FP_SLACK["float32"]
        keep = np.nonzero(at_mid - rad <= float(at_mid.min()) + rad + slack)[0]
        if nodes is not None:  # the same coordinates, one by one
            return self._members(keep, [s[i] for s, i in zip(sub, nodes)], dtype)
        shape = tuple(len(s) for s in sub)
        coords = [s.reshape([-1 if k == i else 1 for k in range(3)]) for i, s in enumerate(sub)]
        if math.prod(shape) * len(keep) <= MEMBERS_AT_ONCE:  # small: one call for all members
            return np.broadcast_to(self._members(keep, coords, dtype), shape)
        best = None
        for idx in keep:  # a member outside every node of the block skips its inner term
            sd = self.primitives[idx].signed_distance(coords, dtype, bool(at_mid[idx] - rad > OUTSIDE_MARGIN))
            best = sd if best is None else np.minimum(best, sd)
        return np.broadcast_to(best, shape)

    def _members(self, keep: np.ndarray, coords: list[np.ndarray], dtype) -> np.ndarray:
        """``min`` over the members ``keep`` of their :meth:`Primitive.signed_distance` at ``coords``.

        All boxes in one pass and all cylinders in another, each member along a
        leading axis: the same operations in the same order as the member's own
        :meth:`Primitive.signed_distance`, so the same values (a rotation entry it
        skips is zero here, and adding a zero product changes no sum but the sign
        of a zero, which only enters through ``abs`` or a square). Fewer calls than
        one per member, for blocks too small to hide a call's cost.
        """
        best = None
        for is_box in (True, False):
            sel = keep[self._boxes[keep] == is_box]
            if not sel.size:
                continue
            lead = (-1,) + (1,) * max(np.ndim(x) for x in coords)
            d = [np.asarray(x, dtype)[None] - self._centres[sel, j].astype(dtype).reshape(lead)
                 for j, x in enumerate(coords)]
            R = self._rotations_kept[sel].astype(dtype)
            u = [(R[:, 0, i].reshape(lead) * d[0] + R[:, 1, i].reshape(lead) * d[1])
                 + R[:, 2, i].reshape(lead) * d[2] for i in range(3)]
            half = self._halves[sel].astype(dtype)
            if is_box:
                q = [np.abs(u[i]) - half[:, i].reshape(lead) for i in range(3)]
            else:
                q = [np.sqrt(u[0] * u[0] + u[1] * u[1]) - half[:, 0].reshape(lead),
                     np.abs(u[2]) - half[:, 2].reshape(lead)]
            out2 = None
            for qi in q:
                pos = np.maximum(qi, dtype(0))
                pos = pos * pos
                out2 = pos if out2 is None else out2 + pos
            inner = q[0]
            for qi in q[1:]:
                inner = np.maximum(inner, qi)
            sd = (np.sqrt(out2) + np.minimum(inner, dtype(0))).min(axis=0)
            best = sd if best is None else np.minimum(best, sd)
        return best

    def at_nodes(self, axes: Sequence[np.ndarray], mask: np.ndarray) -> np.ndarray:
        """The field (float64) at the nodes of the grid of ``axes`` where ``mask`` holds, C order.

        Equal, value for value, to :meth:`at_points` of those nodes: each member's
        signed distance is the same float64 expression of the same coordinates,
        and the culled :meth:`evaluate` on the nodes' bounding box is the minimum
        over all members. Only that box is evaluated (its blocks culled), and no
        array of points or per-member values is formed.
        """
        box = bounding_box(mask)
        values = self.evaluate([np.asarray(a)[s] for a, s in zip(axes, box)], np.float64)
        return values[mask[box]]

    def max_at_nodes(self, axes: Sequence[np.ndarray], mask: np.ndarray, floor: float = -math.inf
                     ) -> tuple[float, tuple[int, ...] | None]:
        """The largest field value (float64) at the masked nodes, if above ``floor``, and its node.

        Returns ``(m, index)``: ``m = max over the masked nodes`` and ``index`` the
        first node in C order that reaches it, equal to :meth:`at_nodes`'s ``max``
        and ``argmax``, whenever that maximum exceeds ``floor``; otherwise
        ``(-inf, None)`` or a value ``<= floor``. The masked nodes' bounding box
        is cut into blocks of MAX_BLOCK nodes per axis; the field over a block of
        centre ``m`` and half-diagonal ``rho`` is at most ``min_i sd_i(m) + rho``
        (each member is 1-Lipschitz), so the blocks are visited from the largest
        such bound down, and once a bound is below both the best value found and
        ``floor`` (by twice FP_SLACK's float32 allowance, far above the float64
        rounding of either) no
        later block can hold a larger value: it is not evaluated. Each evaluated
        block's values are those of :meth:`evaluate` (the same expression at the
        same coordinates).
        """
        box = bounding_box(mask)
        axes = [np.asarray(a, np.float64)[s] for a, s in zip(axes, box)]
        sub_mask = mask[box]
        n = sub_mask.shape
        nb = [-(-m // MAX_BLOCK) for m in n]
        padded = np.zeros([b * MAX_BLOCK for b in nb], bool)
        padded[:n[0], :n[1], :n[2]] = sub_mask
        # the blocks holding a masked node, in C order, and their first and last coordinates
        held = np.argwhere(padded.reshape(nb[0], MAX_BLOCK, nb[1], MAX_BLOCK, nb[2], MAX_BLOCK)
                           .any(axis=(1, 3, 5)))
        first = np.stack([a[i * MAX_BLOCK] for a, i in zip(axes, held.T)], axis=1)
        last = np.stack([a[np.minimum(i * MAX_BLOCK + MAX_BLOCK - 1, m - 1)]
                         for a, i, m in zip(axes, held.T, n)], axis=1)
        rad = 0.5 * np.linalg.norm(last - first, axis=1)
        bounds = self.distances_at_many(0.5 * (first + last)).min(axis=1) + rad
        best, where = -math.inf, None
        for b in np.argsort(-bounds, kind="stable"):
            bound = float(bounds[b])
            sl = tuple(slice(int(i) * MAX_BLOCK, int(i) * MAX_BLOCK + MAX_BLOCK) for i in held[b])
            sub = [a[t] for a, t in zip(axes, sl)]
            if bound + 2.0 * FP_SLACK["float32"] < max(best, floor):
                break
            held_nodes = np.nonzero(sub_mask[sl])  # C order
            vals = self._block(sub, np.float64, held_nodes)  # the masked nodes only
            j = int(np.argmax(vals))
            m = float(vals[j])
            if m > best or (m == best and m > -math.inf):
                at = tuple(int(t.start + i[j] + b.start) for t, i, b in zip(sl, held_nodes, box))
                if m > best or at < where:  # a tie: the first in C order
                    best, where = m, at
        return best, where

    def _runs(self, pts: np.ndarray):
        """Runs of POINT_RUN consecutive points: ``(starts, owner, keep, bound)``.

        ``owner[p]`` is point ``p``'s run; a run's points lie within ``rho`` of its
        centre ``m`` (the farthest of them); ``keep[r, i]``: the culling test of
        :meth:`evaluate` on run ``r`` for member ``i``; ``bound[r] = min_i sd_i(m) + rho``.
        """
        n = len(pts)
        runs = -(-n // POINT_RUN)
        starts = np.arange(runs) * POINT_RUN
        owner = np.arange(n) // POINT_RUN
        centre = np.add.reduceat(pts, starts, axis=0) / np.diff(np.append(starts, n))[:, None]
        far = np.zeros(runs * POINT_RUN)  # each point's distance to its run's centre, padded
        far[:n] = np.linalg.norm(pts - centre[owner], axis=1)
        rad = far.reshape(runs, POINT_RUN).max(axis=1)
        d = self.distances_at_many(centre)
        least = d.min(axis=1, keepdims=True)
        keep = d - rad[:, None] <= least + rad[:, None] + 2.0 * FP_SLACK["float32"]
        return starts, owner, keep, least[:, 0] + rad

    def argmax_points(self, points: np.ndarray) -> int:
        """``np.argmax`` of :meth:`at_points` (float64): the first point where the field is largest.

        The points are taken in runs of POINT_RUN (:meth:`_runs`); over a run of
        centre ``m`` and radius ``rho`` the field is at most ``min_i sd_i(m) + rho``,
        so the runs are evaluated from the largest such bound down until a bound is
        below the best value found (by FP_SLACK's float32 allowance, far above
        float64 rounding): no later run can reach it.
        Each value is the one :meth:`at_points` gives (:meth:`_members`).
        """
        pts = np.asarray(points, np.float64)
        starts, _, keep, bound = self._runs(pts)
        best, where = -math.inf, None
        for r in np.argsort(-bound, kind="stable"):
            if bound[r] + 2.0 * FP_SLACK["float32"] < best:
                break
            run = pts[starts[r]:starts[r] + POINT_RUN]
            vals = self._members(np.flatnonzero(keep[r]), [run[:, j] for j in range(3)], np.float64)
            j = int(np.argmax(vals))
            if vals[j] > best or (vals[j] == best and starts[r] + j < where):
                best, where = float(vals[j]), int(starts[r] + j)
        return where

    def at_points(self, points: np.ndarray, dtype: type = np.float64) -> np.ndarray:
        """The field at an array of points ``(n, 3)`` (mm), no culling."""
        pts = np.asarray(points, np.float64)
        coords = [pts[:, i] for i in range(3)]
        return np.min([p.signed_distance(coords, np.dtype(dtype).type) for p in self.primitives],
                      axis=0)


def tile_length(n: int) -> int:
    """Nodes per tile along an axis of ``n`` nodes: at most TILE, as few tiles as that
    allows, of equal length (the padding of the last one is under one node per tile)."""
    return -(-n // -(-n // TILE))


class Tiling:
    """The tiles of one grid for :meth:`BodySet.evaluate`, evaluated all at once or in parts (mm).

    ``upper[t]`` is ``u = min_i sd_i(m) + rho`` of tile ``t`` (float64): every
    node of the tile has a field value at most ``u`` (before rounding to the
    dtype); ``lower[t] = min_i (sd_i(m) - rho)`` is at most the field there.
    :meth:`values` gives the whole grid, or the grid with some tiles left at
    ``-inf``; :meth:`fill` evaluates such tiles later (:meth:`hold` writes a value
    per tile instead). A node's value
    never depends on the tiles evaluated with it (the same primitives, kept by
    the same test of its tile, in the same order, on the same coordinates), so
    every evaluated node holds the value :meth:`BodySet.evaluate` gives.
    """

    def __init__(self, body: BodySet, axes: list[np.ndarray], dtype):
        self.body, self.axes, self.dtype = body, axes, dtype
        self.n = [len(a) for a in axes]
        self.t = [tile_length(m) for m in self.n]  # nodes per tile, per axis
        self.nb = [-(-m // t) for m, t in zip(self.n, self.t)]
        tiles = []  # per axis: (tiles, t) coordinates, the padding extrapolated
        for a, m, b, t in zip(axes, self.n, self.nb, self.t):
            step = a[-1] - a[-2] if m > 1 else 1.0
            pad = a[-1] + step * np.arange(1, b * t - m + 1)
            tiles.append(np.concatenate([a, pad]).reshape(b, t))
        self.tiles = tiles
        # each tile's centre and half-diagonal, axis by axis (a bound: within rounding of the corners')
        mid = np.stack(np.meshgrid(*[0.5 * (t[:, 0] + t[:, -1]) for t in tiles], indexing="ij"), axis=-1)
        ext = [(t[:, -1] - t[:, 0]) ** 2 for t in tiles]
        rad = 0.5 * np.sqrt(ext[0][:, None, None] + ext[1][None, :, None] + ext[2][None, None, :])
        rad = rad.reshape(-1, 1)
        self.centres, self.radii = mid.reshape(-1, 3), rad[:, 0]
        d = body.distances_at_many(self.centres)
        least = d.min(axis=1, keepdims=True)
        self.keep = d - rad <= least + rad + 2.0 * FP_SLACK["float32"]
        self.outside = d - rad > OUTSIDE_MARGIN  # (tiles, members): the member is outside at every node
        self.upper = (least + rad)[:, 0]
        self.lower = (d - rad).min(axis=1)  # every node of the tile has a field value at least this

    @property
    def count(self) -> int:
        return len(self.upper)

    def tiles_of(self, mask: np.ndarray) -> np.ndarray:
        """Per tile (flat): whether it holds a node of ``mask`` (the grid's shape)."""
        nb, t = self.nb, self.t
        pad = np.zeros([b * m for b, m in zip(nb, t)], bool)
        pad[:self.n[0], :self.n[1], :self.n[2]] = mask
        return pad.reshape(nb[0], t[0], nb[1], t[1], nb[2], t[2]).any(axis=(1, 3, 5)).ravel()

    def tile_of(self, index: Sequence[int]) -> int:
        """The tile that holds the node ``index``."""
        return int(np.ravel_multi_index(tuple(int(i) // t for i, t in zip(index, self.t)), self.nb))

    def _tiles(self, which: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The values ``(len(which),) + t`` of the tiles ``which`` (flat, increasing).

        ``out``: ``(count,) + t``, written at the rows ``which`` instead.
        """
        if out is None:
            out, place = np.full((len(which), *self.t), np.inf, self.dtype), None
        else:
            out[which], place = np.inf, which
        keep, outside = self.keep[which], self.outside[which]
        for i, prim in enumerate(self.body.primitives):
            at = np.flatnonzero(keep[:, i])
            for c0 in range(0, at.size, TILE_BATCH):
                rows = at[c0:c0 + TILE_BATCH]
                away = bool(outside[rows, i].all())
                ti, tj, tk = np.unravel_index(which[rows], self.nb)
                coords = [self.tiles[0][ti][:, :, None, None], self.tiles[1][tj][:, None, :, None],
                          self.tiles[2][tk][:, None, None, :]]
                if place is not None:
                    rows = place[rows]
                out[rows] = np.minimum(out[rows], prim.signed_distance(coords, self.dtype, away))
        return out

    def values(self, skip: np.ndarray | None = None) -> np.ndarray:
        """The field on the grid (C-contiguous); the tiles where ``skip`` holds are ``-inf``."""
        nb, n, t = self.nb, self.n, self.t
        if skip is None:
            out = self._tiles(np.arange(self.count))
        else:
            out = np.full((self.count, *t), -np.inf, self.dtype)
            self._tiles(np.flatnonzero(~skip), out)
        full = out.reshape(nb[0], nb[1], nb[2], t[0], t[1], t[2]).transpose(0, 3, 1, 4, 2, 5)
        return np.ascontiguousarray(full.reshape(nb[0] * t[0], nb[1] * t[1], nb[2] * t[2])[:n[0], :n[1], :n[2]])

    def at_nodes(self, flat: np.ndarray) -> np.ndarray:
        """The field at the grid's nodes ``flat`` (flat indices): the values :meth:`values` gives.

        :meth:`BodySet.at_points` of the same coordinates in the same dtype: every
        member's signed distance by its own operations (:meth:`BodySet._members`),
        their minimum.
        """
        idx = np.unravel_index(flat, self.n)
        members = np.arange(len(self.body.primitives))
        return self.body._members(members, [a[i] for a, i in zip(self.axes, idx)], self.dtype)

    def fill(self, grid: np.ndarray, which: np.ndarray) -> None:
        """Evaluate the tiles ``which`` (flat, increasing) into ``grid`` (from :meth:`values`)."""
        if len(which):
            self._put(grid, which, self._tiles(which))

    def hold(self, grid: np.ndarray, which: np.ndarray, values: np.ndarray) -> None:
        """Write one value per tile (``values``, one per tile of ``which``) at every node of the tiles ``which``."""
        if len(which):
            self._put(grid, which, np.broadcast_to(np.asarray(values, self.dtype)[:, None, None, None],
                                                   (len(which), *self.t)))

    def _put(self, grid: np.ndarray, which: np.ndarray, vals: np.ndarray) -> None:
        """Write the tile values ``vals`` (``(len(which),) + t``) of the tiles ``which`` into ``grid``."""
        ti, tj, tk = np.unravel_index(which, self.nb)
        t = self.t
        i, j, k = (ti[:, None] * t[0] + np.arange(t[0]), tj[:, None] * t[1] + np.arange(t[1]),
                   tk[:, None] * t[2] + np.arange(t[2]))
        n0, n1, n2 = self.n
        ok = (i < n0)[:, :, None, None] & (j < n1)[:, None, :, None] & (k < n2)[:, None, None, :]
        flat = (i[:, :, None, None] * n1 + j[:, None, :, None]) * n2 + k[:, None, None, :]
        grid.reshape(-1)[flat[ok]] = vals[ok]


@dataclass(frozen=True)
class HandBodies:
    """The three body sets of one pose (docs/geometry.md section 2), in mm.

    Attributes:
        rigid: the bare rigid bodies: nine cuboids, six knuckles and the palm plate
            (the escape end of section 6 uses these).
        effective: ``rigid`` plus, per link, the coaxial cylinder of radius
            ``thickness/2 + (1 - max_strain) foam`` (the fit end).
        soft: ``rigid`` plus, per link, the coaxial cylinder of radius
            ``thickness/2 + foam``: the paper's A'_i, rigid and soft parts undeformed.
        r_eff, r_soft: the two cylinder radii (mm).
    """

    rigid: BodySet
    effective: BodySet
    soft: BodySet
    r_eff: float
    r_soft: float


def _objects_mm(design: HandDesign, q1_rad: float, q2_rad: float):
    """Collision objects of the pose: ``(frame, order, geometry, R, p_mm)``; m -> mm here."""
    hm = hand_model(design)
    data = hm.model.createData()
    gdata = hm.geom_model.createData()
    pin.forwardKinematics(hm.model, data, hm.configuration(q1_rad, q2_rad))
    pin.updateGeometryPlacements(hm.model, data, hm.geom_model, gdata)
    out = []
    for i, obj in enumerate(hm.geom_model.geometryObjects):
        oMg = gdata.oMg[i]
        frame = hm.model.frames[obj.parentFrame].name
        order = int(obj.name.rsplit("_", 1)[1])
        out.append((frame, order, obj.geometry, np.array(oMg.rotation),
                    M_TO_MM * np.array(oMg.translation)))
    return out


def hand_bodies(design: HandDesign, q1_deg: float, q2_deg: float, foam: float | None = None,
                max_strain: float | None = None) -> HandBodies:
    """The rigid, effective and soft bodies of all three fingers and the palm (mm).

    Built from the Pinocchio collision model of :func:`hand_model` after forward
    kinematics and ``updateGeometryPlacements``. The URDF writes per link the
    cuboid (Pinocchio object ``<link>_0``), the soft cylinder (``_1``) and, on
    links 1 and 2, the knuckle (``_2``); the palm plate is the palm's object.
    The model's soft cylinders carry the design's nominal foam, so only their
    placement and length are taken from it: the radii come from ``foam`` and
    ``max_strain`` (:meth:`HandDesign.soft_radius`, :meth:`HandDesign.effective_radius`).

    Args:
        design: the hand; q1_deg, q2_deg: the pose (deg, all fingers alike).
        foam: foam thickness (mm), default ``design.foam``.
        max_strain: compressible fraction of the foam, default ``design.max_strain``.
    """
    r_soft = design.soft_radius(foam)
    r_eff = design.effective_radius(foam, max_strain)
    rigid, eff, soft = [], [], []
    for frame, order, geom, R, p in _objects_mm(design, deg_to_rad(q1_deg), deg_to_rad(q2_deg)):
        kind = type(geom).__name__.lower()
        if frame == "palm":
            rigid.append(Primitive("cylinder", p, R, M_TO_MM * np.array(
                [geom.radius, geom.radius, geom.halfLength]), "palm"))
        elif order == 0:
            assert kind == "box", kind
            rigid.append(Primitive("box", p, R, M_TO_MM * np.array(geom.halfSide), "link"))
        elif order == 1:
            assert kind == "cylinder", kind
            hl = M_TO_MM * geom.halfLength
            eff.append(Primitive("cylinder", p, R, np.array([r_eff, r_eff, hl]), "effective"))
            soft.append(Primitive("cylinder", p, R, np.array([r_soft, r_soft, hl]), "soft"))
        else:
            assert kind == "cylinder", kind
            rigid.append(Primitive("cylinder", p, R, M_TO_MM * np.array(
                [geom.radius, geom.radius, geom.halfLength]), "knuckle"))
    base = BodySet(tuple(rigid))
    return HandBodies(base, base + BodySet(tuple(eff)), base + BodySet(tuple(soft)), r_eff, r_soft)


@dataclass(frozen=True)
class DiscSet:
    """Discs of one radius (2-D, mm): the robots of Section III grown or not."""

    centres: np.ndarray  # (n, 2)
    radius: float

    def evaluate(self, axes: Sequence[np.ndarray], dtype: type = np.float32) -> np.ndarray:
        """``min_i |p - c_i| - radius`` on the grid of ``axes`` (two 1-D arrays, mm)."""
        dtype = np.dtype(dtype).type
        x = np.asarray(axes[0], np.float64)[:, None]
        y = np.asarray(axes[1], np.float64)[None, :]
        best = None
        for cx, cy in self.centres:
            dx, dy = (x - cx).astype(dtype), (y - cy).astype(dtype)
            d = np.sqrt(dx * dx + dy * dy)
            best = d if best is None else np.minimum(best, d)
        return best - dtype(self.radius)

    def at_nodes(self, axes: Sequence[np.ndarray], mask: np.ndarray) -> np.ndarray:
        """The field (float64) at the nodes of the grid of ``axes`` where ``mask`` holds, C order."""
        return self.at_points(_nodes(axes, mask))

    def max_at_nodes(self, axes: Sequence[np.ndarray], mask: np.ndarray, floor: float = -math.inf
                     ) -> tuple[float, tuple[int, ...] | None]:
        """:meth:`BodySet.max_at_nodes`: here the maximum over every masked node."""
        vals = self.at_nodes(axes, mask)
        j = int(np.argmax(vals))
        return float(vals[j]), tuple(int(i[j]) for i in np.nonzero(mask))

    def at_points(self, points: np.ndarray, dtype: type = np.float64) -> np.ndarray:
        pts = np.asarray(points, np.float64)
        d = np.linalg.norm(pts[:, None, :] - self.centres[None, :, :], axis=2)
        return (d.min(axis=1) - self.radius).astype(dtype)


def _nodes(axes: Sequence[np.ndarray], mask: np.ndarray) -> np.ndarray:
    """The coordinates ``(n, d)`` of the nodes of the grid of ``axes`` where ``mask`` holds, C order."""
    return np.stack([np.asarray(a)[i] for a, i in zip(axes, np.nonzero(mask))], axis=1)
