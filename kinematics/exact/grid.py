"""Grids and nested fine boxes of the exact checker (mm).

A :class:`Grid` is a regular lattice of spacing ``h`` in ``d = 2`` or ``3``
dimensions; its cells are cubes, so every point lies within ``h sqrt(d) / 2``
of a node. A *fine box* is the closed box between two coarse nodes ``lo`` and
``hi``, sampled with spacing ``h / k``, so every coarse node in it is also a
fine node. A box face on the grid's boundary is a *wall* (the domain holds
every point considered, nothing crosses it); the other faces are *open* and
carry the interface edges of :class:`cagegrasp.kinematics.exact.composite.Composite`,
where the bounds are derived.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import cc3d
import numpy as np
from numpy.typing import ArrayLike
from scipy import ndimage as ndi

from cagegrasp.tolerances import INDEX_ROUND


def cross(dim: int) -> np.ndarray:
    """The 6-neighbour (3-D) or 4-neighbour (2-D) structuring element."""
    return ndi.generate_binary_structure(dim, 1)


def dilate(mask: np.ndarray) -> np.ndarray:
    """``ndi.binary_dilation(mask, cross(mask.ndim))``: a node and its lattice neighbours.

    By one shifted OR per direction (outside the grid counts as False, as
    scipy's default border): the same mask, without scipy's generic structuring loop.
    """
    out = mask.copy()
    for ax in range(mask.ndim):
        up, down = [slice(None)] * mask.ndim, [slice(None)] * mask.ndim
        up[ax], down[ax] = slice(1, None), slice(None, -1)
        out[tuple(up)] |= mask[tuple(down)]
        out[tuple(down)] |= mask[tuple(up)]
    return out


def in_labels(lab: np.ndarray, keys: np.ndarray, n: int) -> np.ndarray:
    """``np.isin(lab, keys)`` for labels ``0..n`` (:func:`label`'s): by a table of the keys."""
    table = np.zeros(n + 1, bool)
    table[keys] = True
    return np.take(table, lab, mode="clip")  # every label indexes the table


def label(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """``ndi.label(mask, cross(mask.ndim))``: the 6- (4-) connected components of a mask.

    The same labels, int32, numbered in the raster order of each component's first
    node (as scipy numbers them), by connected-components-3d, which labels such a
    mask two to three times faster than ``scipy.ndimage.label``.
    """
    lab, n = cc3d.connected_components(mask, connectivity=6 if mask.ndim == 3 else 4,
                                       return_N=True, out_dtype=np.uint32)
    return lab.view(np.int32), int(n)


@dataclass(frozen=True)
class Grid:
    """Nodes ``origin + h * index``, ``0 <= index < shape`` (mm)."""

    origin: np.ndarray
    h: float
    shape: tuple[int, ...]

    @property
    def dim(self) -> int:
        return len(self.shape)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    @property
    def edge_loss(self) -> float:
        """``a = h/2``: half an edge."""
        return 0.5 * self.h

    @property
    def cover(self) -> float:
        """``b = h sqrt(d) / 2``: every point lies this close to a node (cube half-diagonal)."""
        return 0.5 * self.h * math.sqrt(self.dim)

    def axes(self) -> list[np.ndarray]:
        return [o + self.h * np.arange(n) for o, n in zip(self.origin, self.shape)]

    def point(self, index: Sequence[int]) -> np.ndarray:
        return self.origin + self.h * np.asarray(index, float)

    def box(self, lo: ArrayLike, hi: ArrayLike, k: int) -> "Grid":
        """The fine grid of spacing ``h / k`` on the closed box between nodes ``lo`` and ``hi``."""
        lo, hi = np.asarray(lo), np.asarray(hi)
        return Grid(self.origin + self.h * lo, self.h / k, tuple(int(n) for n in (hi - lo) * k + 1))

    @staticmethod
    def aligned(anchor: ArrayLike, lower: ArrayLike, upper: ArrayLike, h: float) -> "Grid":
        """A grid of spacing ``h`` covering ``[lower, upper]`` with ``anchor`` on a node."""
        anchor, lower, upper = (np.asarray(v, float) for v in (anchor, lower, upper))
        below = np.ceil((anchor - lower) / h - INDEX_ROUND)
        origin = anchor - below * h
        shape = np.ceil((upper - origin) / h - INDEX_ROUND).astype(int) + 1
        return Grid(origin, float(h), tuple(int(n) for n in shape))


def bounding_box(mask: np.ndarray, grow: int = 0) -> tuple[slice, ...]:
    """The slices of the smallest box holding every node of ``mask`` (not empty), grown by ``grow``.

    From the mask's projections on the axes (no index arrays of its nodes).
    """
    out = []
    for ax in range(mask.ndim):
        on = np.flatnonzero(np.any(mask, axis=tuple(a for a in range(mask.ndim) if a != ax)))
        out.append(slice(max(int(on[0]) - grow, 0), int(on[-1]) + 1 + grow))
    return tuple(out)


def unique(values: np.ndarray) -> np.ndarray:
    """The sorted distinct values of an array (no NaN): ``np.unique``'s answer.

    By a sort and a comparison of neighbours: numpy 2's ``np.unique`` hashes
    integers first, about twenty times slower on the arrays of this package.
    """
    s = np.sort(np.ravel(values))
    if s.size < 2:
        return s
    keep = np.empty(s.size, bool)
    keep[0] = True
    np.not_equal(s[1:], s[:-1], out=keep[1:])
    return s[keep]


def open_faces(lo: np.ndarray, hi: np.ndarray, shape: Sequence[int]) -> list[tuple[int, int]]:
    """The faces ``(axis, 0 | 1)`` of box ``[lo, hi]`` that do not lie on the grid's boundary.

    A face on the grid's boundary is a wall: no point beyond it is ever mapped
    (the domain holds every point considered), so nothing crosses it.
    """
    out = []
    for ax in range(len(shape)):
        if lo[ax] > 0:
            out.append((ax, 0))
        if hi[ax] < shape[ax] - 1:
            out.append((ax, 1))
    return out


def interface_pairs(fine_shape: Sequence[int], k: int, lo: np.ndarray,
                    faces: Sequence[tuple[int, int]]) -> tuple[np.ndarray, np.ndarray]:
    """Interface edges of a box: flat-free ``(coarse index (n, d), fine index (n, d))``.

    Each fine node on an open face is joined to the coarse nodes within
    ``(1 + 1/k) / 2`` coarse spacings in every coordinate (they lie on the same
    face). A fine node at a coarse position is joined to that coarse node only.
    The condition holds coordinate by coordinate, so a face's pairs are the
    product of the pairs of its axes (:func:`_axis_pairs`); a node on two faces
    appears once per face.
    """
    fine_shape = [int(n) for n in fine_shape]
    d = len(fine_shape)
    pc, pf = [], []
    along = [_axis_pairs(n, k) for n in fine_shape]
    for ax, side in faces:
        axes = list(along)
        i = 0 if side == 0 else fine_shape[ax] - 1  # a coarse position: i = k * (i // k)
        axes[ax] = (np.array([i]), np.array([i // k]))
        pick = [g.ravel() for g in np.meshgrid(*[np.arange(f.size) for f, _ in axes], indexing="ij")]
        pf.append(np.stack([f[p] for (f, _), p in zip(axes, pick)], axis=1))
        pc.append(np.stack([c[p] for (_, c), p in zip(axes, pick)], axis=1) + np.asarray(lo))
    if not pc:
        return np.zeros((0, d), np.int64), np.zeros((0, d), np.int64)
    return np.concatenate(pc), np.concatenate(pf)


def interface_flat(fine_shape: Sequence[int], k: int, lo: np.ndarray, faces: Sequence[tuple[int, int]],
                   coarse_shape: Sequence[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`interface_pairs` as flat indices: ``(coarse flat, fine flat, at a coarse position)``.

    The same pairs in the same order (C order over each face's product of axis
    pairs), each flat index the sum of its coordinates times the strides, formed
    by broadcasting instead of index arrays per axis.
    """
    fine_shape, coarse_shape = [int(n) for n in fine_shape], [int(n) for n in coarse_shape]
    d = len(fine_shape)
    fs = [math.prod(fine_shape[a + 1:]) for a in range(d)]
    cs = [math.prod(coarse_shape[a + 1:]) for a in range(d)]
    along = [_axis_pairs(n, k) for n in fine_shape]
    pc, pf, pk = [], [], []
    for ax, side in faces:
        axes = list(along)
        i = 0 if side == 0 else fine_shape[ax] - 1
        axes[ax] = (np.array([i]), np.array([i // k]))
        fine, coarse, at = np.zeros((1,) * d, np.int64), np.zeros((1,) * d, np.int64), np.ones((1,) * d, bool)
        for a, (f, c) in enumerate(axes):
            shape = [1] * d
            shape[a] = -1
            fine = fine + (f * fs[a]).reshape(shape)
            coarse = coarse + ((c + int(lo[a])) * cs[a]).reshape(shape)
            at = at & (f % k == 0).reshape(shape)
        pf.append(fine.ravel())
        pc.append(coarse.ravel())
        pk.append(np.broadcast_to(at, fine.shape).ravel())
    if not pc:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, bool)
    return np.concatenate(pc), np.concatenate(pf), np.concatenate(pk)


def _axis_pairs(n: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Along one axis of ``n`` fine nodes: ``(fine index, coarse index)`` within ``(1 + 1/k) / 2``.

    Fine node ``i = q k + r`` lies ``r / k`` coarse spacings above coarse node ``q``
    and ``(k - r) / k`` below ``q + 1``: within ``(k + 1) / (2k)`` of ``q`` iff
    ``2 r <= k + 1``, of ``q + 1`` (for ``r > 0``) iff ``2 r >= k - 1``.
    """
    i = np.arange(n, dtype=np.int64)
    q, r = np.divmod(i, k)
    low, high = 2 * r <= k + 1, (r > 0) & (2 * r >= k - 1)
    return np.concatenate([i[low], i[high]]), np.concatenate([q[low], q[high] + 1])


def subtract_box(b: tuple[ArrayLike, ArrayLike], a: tuple[ArrayLike, ArrayLike]
                 ) -> list[tuple[np.ndarray, np.ndarray]]:
    """``b`` minus the interior of ``a`` as disjoint boxes (inclusive node ranges) sharing faces."""
    blo, bhi = np.array(b[0]), np.array(b[1])
    alo, ahi = np.array(a[0]), np.array(a[1])
    if np.any(alo >= bhi) or np.any(blo >= ahi):
        return [(blo, bhi)]
    out = []
    lo, hi = blo.copy(), bhi.copy()
    for ax in range(len(lo)):
        if lo[ax] < alo[ax]:
            h2 = hi.copy()
            h2[ax] = alo[ax]
            out.append((lo.copy(), h2))
            lo[ax] = alo[ax]
        if hi[ax] > ahi[ax]:
            l2 = lo.copy()
            l2[ax] = ahi[ax]
            out.append((l2, hi.copy()))
            hi[ax] = ahi[ax]
    return [(x, y) for x, y in out if np.all(y > x)]
