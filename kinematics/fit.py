"""The fit sphere: the largest sphere on the hand axis clear of the effective bodies.

docs/geometry.md section 3, ``R_fit``: the centre on the axis at a height
``z in [0, h_open]``, clear of the palm (``z >= R``) and of every effective rigid
body and knuckle. For a centre on the axis the nearest point of a finger's body
lies in its flexion plane, so this is a 2-D distance in ``(r, z)``; by symmetry
one finger gives the distances of all three. Backend-neutral (``ops``), like
:mod:`cagegrasp.kinematics.geometry`; :func:`fit_radius_numeric` is the numpy
maximisation over ``z``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import numpy as np

from cagegrasp.kinematics.backend import stack_rows
from cagegrasp.kinematics.geometry import Disc, Rect

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from cagegrasp.kinematics.backend import Ops, Value


def rect_signed_distance(pr: Value, pz: Value, rect: Rect, ops: Ops) -> Value:
    """Signed distance from ``(pr, pz)`` to the rectangle (mm; negative inside)."""
    dr, dz = pr - rect.cr, pz - rect.cz
    qs = ops.fabs(dr * rect.ar + dz * rect.az) - rect.hs
    qt = ops.fabs(dr * rect.nr + dz * rect.nz) - rect.ht
    outside = ops.sqrt_nonneg(ops.fmax(qs, 0.0) ** 2 + ops.fmax(qt, 0.0) ** 2)
    return outside + ops.fmin(ops.fmax(qs, qt), 0.0)


def fit_clearance(z: Value, effective: Sequence[Rect], knuckles: Sequence[Disc], ops: Ops) -> Value:
    """Radius of the largest sphere centred on the hand axis at height ``z``.

    ``min(z, sd(effective rects), |c - knuckle| - radius)``: the palm (``z >= R``)
    and every effective rigid body and knuckle of one finger; by the hand's
    symmetry the other fingers give the same distances (docs/geometry.md section 3).
    """
    out = z
    for rc in effective:
        out = ops.fmin(out, rect_signed_distance(0.0 * z, z, rc, ops))
    for dc in knuckles:
        out = ops.fmin(out, ops.sqrt_nonneg(dc.cr ** 2 + (z - dc.cz) ** 2) - dc.radius)
    return out


def _stacked(parts, fields, n):
    """The parts' fields stacked on a leading axis, broadcast to ``(len(parts), 1, n)``."""
    return {k: stack_rows([getattr(p, k) for p in parts], n)[:, None, :] for k in fields}


def axis_rect_distance(z: np.ndarray, cz: Value, az: Value, nz: Value, hs: Value, ht: Value, c_s: Value,
                       c_t: Value) -> np.ndarray:
    """:func:`rect_signed_distance` of the axis points ``(0, z)`` (numpy, mm), in place: the
    same operations in the same order (``a + b`` written ``b += a``), so the same numbers.

    ``c_s = (0 - c_r) a_r`` and ``c_t = (0 - c_r) n_r`` are the axis point's ``r = 0``
    terms, computed once by the caller; every argument broadcasts against ``z``.
    """
    qs, qt = _axis_terms(z, cz, az, nz, hs, c_s, c_t)
    qt -= ht
    return _rect_tail(qs, qt)


def _axis_terms(z: np.ndarray, cz: Value, az: Value, nz: Value, hs: Value, c_s: Value, c_t: Value) -> tuple:
    """``(|(z - c_z) a_z + c_s| - h_s, |(z - c_z) n_z + c_t|)``: the axis points' terms of
    :func:`rect_signed_distance` that do not depend on the half thickness (new arrays)."""
    dz = z - cz
    qs = dz * az
    qs += c_s
    np.abs(qs, out=qs)
    qs -= hs
    qn = dz
    qn *= nz
    qn += c_t
    np.abs(qn, out=qn)
    return qs, qn


def _rect_tail(qs: np.ndarray, qt: np.ndarray) -> np.ndarray:
    """:func:`rect_signed_distance` from ``q_s = |s| - h_s`` and ``q_t = |t| - h_t`` (both
    overwritten): ``sqrt(max(q_s, 0)^2 + max(q_t, 0)^2) + min(max(q_s, q_t), 0)``, in place."""
    inside = np.maximum(qs, qt)
    np.minimum(inside, 0.0, out=inside)
    np.maximum(qs, 0.0, out=qs)
    qs *= qs
    np.maximum(qt, 0.0, out=qt)
    qt *= qt
    qs += qt
    np.sqrt(qs, out=qs)
    qs += inside
    return qs


def axis_rect_rows(z: np.ndarray, cz: Value, az: Value, nz: Value, hs: Value, c_s: Value, c_t: Value,
                   hts: Sequence[tuple]) -> list:
    """``[axis_rect_distance(z, cz, az, nz, hs, ht, c_s, c_t)[rows] for ht, rows in hts]``: one
    rectangle axis at several half thicknesses (a soft part and an effective body), the same
    numbers; the terms that do not depend on ``ht`` (``|(z - c_z) a_z + c_s| - h_s`` and
    ``|(z - c_z) n_z + c_t|``) computed once for all, ``rows`` (an index of ``z``'s first axis)
    taken from them (the last entry in place: no copy)."""
    qs, qn = _axis_terms(z, cz, az, nz, hs, c_s, c_t)
    last = len(hts) - 1
    return [_rect_tail(qs[rows] if i == last else np.array(qs[rows]), qn[rows] - ht)
            for i, (ht, rows) in enumerate(hts)]


#: Rounding allowance (mm) of the Lipschitz bound that skips hopeless brackets in
#: :func:`fit_radius_numeric`: far above the clearance's rounding (~1e-13 mm), far below
#: any bracket that could matter.
LIPSCHITZ_SLACK = 1e-9  # tol-ok: a rounding allowance, documented above


def _clearance(rect: dict, disc: dict):
    """``fit_clearance`` of stacked parts (fields ``(parts, 1, m)``) at heights ``(k, m)``.

    :func:`axis_rect_distance` and the knuckles' distances (the same operations in the
    same order, in place); the axis point's ``r = 0`` terms once per call.
    """
    c_s, c_t = (0.0 - rect["cr"]) * rect["ar"], (0.0 - rect["cr"]) * rect["nr"]
    kr2 = disc["cr"] ** 2

    def clearance(z):
        zz = z[None]
        sd = axis_rect_distance(zz, rect["cz"], rect["az"], rect["nz"], rect["hs"], rect["ht"],
                                c_s, c_t).min(axis=0)
        t = zz - disc["cz"]
        t *= t
        t += kr2
        np.sqrt(t, out=t)
        t -= disc["radius"]
        return np.minimum(z, np.minimum(sd, t.min(axis=0)))

    return clearance


def fit_radius_numeric(h_open: ArrayLike, effective: Sequence[Rect], knuckles: Sequence[Disc],
                       samples: int = 129, refine: int = 3, points: int = 33,
                       levels: int = 9, sampled: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``R_fit = max_{z in [0, h_open]} fit_clearance(z)`` on the numpy path.

    ``fit_clearance`` is 1-Lipschitz in ``z`` and, piece by piece, the minimum of
    convex functions of ``z`` (distances to convex sets along a line), so its local
    maxima are isolated. It is sampled at ``samples`` heights; the ``refine`` best
    local maxima of the samples are refined together by nested grids of ``points``
    heights, each level keeping one spacing either side of its best point, so a
    level shrinks the brackets ``(points - 1) / 2``-fold: with the defaults from
    ``2 h_open / 128`` to below 1e-10 mm after 9 levels (the reference path); the
    optimiser's fast evaluator uses fewer points and levels (~1e-7 mm). Every
    evaluated height is a lower bound of ``R_fit``. A bracket whose sample lies more
    than its reach (its heights' largest distance from the sample) below the best sample
    is not refined: by the Lipschitz bound it could not raise the maximum, so the result
    is the same (tests/test_fit_brackets.py). The parts are stacked so that a
    call costs a fixed number of numpy operations whatever the number of poses;
    the distances are :func:`rect_signed_distance`'s.

    Args:
        h_open: the tip-opening heights (mm), the top of the centre's interval.
        effective: the three effective rectangles of one finger.
        knuckles: its knuckle discs.
        sampled: ``fit_clearance`` at the samples (``(samples, n)``) if the caller has it
            (:func:`~cagegrasp.kinematics.soft_sound.axis_samples`, shared with the axis
            certificate's rows): the same numbers.

    Returns:
        ``(R_fit, z_fit)``, arrays of ``h_open``'s shape (mm).
    """
    shape = np.shape(h_open)
    h_open = np.atleast_1d(np.asarray(h_open, dtype=float)).ravel()
    n = h_open.size
    rect = _stacked(effective, ("cr", "cz", "ar", "az", "nr", "nz", "hs", "ht"), n)
    disc = _stacked(knuckles, ("cr", "cz", "radius"), n)
    cols = np.arange(n)
    zs = np.linspace(0.0, 1.0, samples)[:, None] * h_open[None, :]
    own = _clearance(rect, disc)
    f = own(zs) if sampled is None else sampled
    best, best_z = f.max(axis=0), zs[f.argmax(axis=0), cols]
    pad = np.full((1, n), -np.inf)
    padded = np.vstack([pad, f, pad])
    is_peak = (padded[1:-1] >= padded[:-2]) & (padded[1:-1] >= padded[2:])
    order = np.argsort(-np.where(is_peak, f, -np.inf), axis=0, kind="stable")[:refine]
    kk = order.shape[0]
    step = h_open / (samples - 1)
    # A bracket's heights stay within ``reach`` of its sample (each level's range is its
    # centre +- the level's half width), and the clearance is 1-Lipschitz: a bracket whose
    # sample is more than ``reach`` below the samples' best can never raise ``best``
    # (``take`` below is False at every level), so it is not evaluated (-inf stands for it).
    reach = step * sum((2.0 / (points - 1)) ** i for i in range(levels))
    live = np.flatnonzero((f[order, cols[None, :]] + (reach + LIPSCHITZ_SLACK) >= best).ravel())
    # Only each pose's first bracket (its best sample's, always live) is live, as at most
    # small calls: ``live`` is then ``arange(n)``, whose brackets are the poses' own, so
    # they are refined on the samples' own parts (gathering every pose in order would
    # copy them), and the skipped brackets' -inf never beats ``best``.
    first_only = live.size == n and (n == 0 or live[-1] == n - 1)
    pose = cols if first_only else np.tile(cols, kk)[live]   # the pose of each live bracket
    clearance = own if first_only else _clearance(
        {k: np.take(a, pose, axis=2) for k, a in rect.items()},   # (C-ordered;
        {k: np.take(a, pose, axis=2) for k, a in disc.items()})   # a[:, :, pose] is not)
    centre = (order * step[None, :]).ravel()[live]      # the live brackets' centres
    half, top, idx = step[pose], h_open[pose], np.arange(live.size)
    v = np.linspace(-1.0, 1.0, points)
    fk_all, c_all = np.full(kk * n, -np.inf), np.zeros(kk * n)
    for _ in range(levels):
        z = np.clip(centre[None, :] + v[:, None] * half[None, :], 0.0, top[None, :])
        fz = clearance(z)
        k = fz.argmax(axis=0)
        centre, fk = z[k, idx], fz[k, idx]
        fk_all[live], c_all[live] = fk, centre
        fk2, c2 = fk_all.reshape(kk, n), c_all.reshape(kk, n)
        for j in range(1 if first_only else kk):  # in order of their samples: the first wins ties
            take = fk2[j] > best
            best, best_z = np.where(take, fk2[j], best), np.where(take, c2[j], best_z)
        half = half * 2.0 / (points - 1)
    return best.reshape(shape), best_z.reshape(shape)

