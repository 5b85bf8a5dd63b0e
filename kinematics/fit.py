"""The fit sphere: the largest sphere on the hand axis clear of the effective bodies.

hand-geometry.md section 3, ``R_fit``: the centre on the axis at a height
``z in [0, h_open]``, clear of the palm (``z >= R``) and of every effective rigid
body and knuckle. For a centre on the axis the nearest point of a finger's body
lies in its flexion plane, so this is a 2-D distance in ``(r, z)``; by symmetry
one finger gives the distances of all three. Backend-neutral (``ops``), like
:mod:`cagegrasp.kinematics.geometry`; :func:`fit_radius_numeric` is the numpy
maximisation over ``z``.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from cagegrasp.kinematics.backend import NP
from cagegrasp.kinematics.geometry import Disc, Rect


def rect_signed_distance(pr, pz, rect: Rect, ops):
    """Signed distance from ``(pr, pz)`` to the rectangle (mm; negative inside)."""
    dr, dz = pr - rect.cr, pz - rect.cz
    qs = ops.fabs(dr * rect.ar + dz * rect.az) - rect.hs
    qt = ops.fabs(dr * rect.nr + dz * rect.nz) - rect.ht
    outside = ops.sqrt(ops.fmax(qs, 0.0) ** 2 + ops.fmax(qt, 0.0) ** 2)
    return outside + ops.fmin(ops.fmax(qs, qt), 0.0)


def fit_clearance(z, effective: Sequence[Rect], knuckles: Sequence[Disc], ops):
    """Radius of the largest sphere centred on the hand axis at height ``z``.

    ``min(z, sd(effective rects), |c - knuckle| - radius)``: the palm (``z >= R``)
    and every effective rigid body and knuckle of one finger; by the hand's
    symmetry the other fingers give the same distances (hand-geometry.md 3).
    """
    out = z
    for rc in effective:
        out = ops.fmin(out, rect_signed_distance(0.0 * z, z, rc, ops))
    for dc in knuckles:
        out = ops.fmin(out, ops.sqrt(dc.cr ** 2 + (z - dc.cz) ** 2) - dc.radius)
    return out


def fit_radius_numeric(h_open, effective, knuckles, samples: int = 129, refine: int = 3,
                       points: int = 33, levels: int = 9):
    """``R_fit = max_{z in [0, h_open]} fit_clearance(z)`` on the numpy path.

    ``fit_clearance`` is 1-Lipschitz in ``z`` and, piece by piece, the minimum of
    convex functions of ``z`` (distances to convex sets along a line), so its local
    maxima are isolated. It is sampled at ``samples`` heights; the ``refine`` best
    local maxima of the samples are refined together by nested grids of ``points``
    heights, each level keeping one spacing either side of its best point: the
    bracket shrinks 16-fold a level, from ``2 h_open / 128`` to below 1e-10 mm
    after 9 levels. Every evaluated height is a lower bound of ``R_fit``.

    Returns:
        ``(R_fit, z_fit)``, arrays of the poses' shape.
    """
    h_open = np.asarray(h_open, dtype=float)
    u = np.linspace(0.0, 1.0, samples).reshape((samples,) + (1,) * h_open.ndim)
    zs = u * h_open
    f = np.broadcast_to(fit_clearance(zs, effective, knuckles, NP), zs.shape)
    best = f.max(axis=0)
    best_z = np.take_along_axis(zs, f.argmax(axis=0)[None], axis=0)[0]
    # local maxima of the samples, best first
    pad = np.full((1,) + f.shape[1:], -np.inf)
    padded = np.concatenate([pad, f, pad])
    is_peak = (padded[1:-1] >= padded[:-2]) & (padded[1:-1] >= padded[2:])
    order = np.argsort(-np.where(is_peak, f, -np.inf), axis=0)[:refine]  # (refine, ...)
    step = h_open / (samples - 1)
    lo = np.maximum(order * step - step, 0.0)
    hi = np.minimum(order * step + step, h_open)
    v = np.linspace(0.0, 1.0, points).reshape((points,) + (1,) * lo.ndim)
    for _ in range(levels):
        zz = lo + v * (hi - lo)                        # (points, refine, ...)
        ff = np.broadcast_to(fit_clearance(zz, effective, knuckles, NP), zz.shape)
        k = ff.argmax(axis=0)[None]
        zk = np.take_along_axis(zz, k, axis=0)[0]      # (refine, ...)
        fk = np.take_along_axis(ff, k, axis=0)[0]
        j = fk.argmax(axis=0)[None]
        cand_f = np.take_along_axis(fk, j, axis=0)[0]
        cand_z = np.take_along_axis(zk, j, axis=0)[0]
        take = cand_f > best
        best = np.where(take, cand_f, best)
        best_z = np.where(take, cand_z, best_z)
        spacing = (hi - lo) / (points - 1)
        lo, hi = np.maximum(zk - spacing, lo), np.minimum(zk + spacing, hi)
    return best, best_z
