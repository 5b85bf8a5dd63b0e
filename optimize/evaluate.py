"""Fast numeric quantities from the named pieces (:mod:`cagegrasp.optimize.pieces`).

The same definitions as :func:`cagegrasp.kinematics.quantities.batch_quantities`
(docs/geometry.md section 3), evaluated from the handful of points that can
carry the extrema instead of the full candidate-height enumeration, so that one
pose costs microseconds rather than the reference path's ~90 ms floor per call.
It is used to classify the structure (:class:`~cagegrasp.optimize.pieces.Mode`)
of grid cells and solutions, and by :func:`~cagegrasp.optimize.select.select_pose`
to report margins without the reference call. The optimiser's final answers
are always re-evaluated by the reference path; the test suite checks that both
agree on random poses.

Inside the domain (``|beta| <= 80 deg``) every formula is exact; outside it the
values are those of the nearest region's formulas and the pose is flagged not
applicable, as the reference does.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import numpy as np

from cagegrasp.design.hand import HandDesign
from cagegrasp.kinematics import geometry as geo
from cagegrasp.kinematics.backend import stack_rows
from cagegrasp.kinematics.fit import fit_radius_numeric
from cagegrasp.kinematics.pose_checks import collision_free, in_domain, palm_low
from cagegrasp.kinematics.quantities import BatchQuantities
from cagegrasp.kinematics.soft_sound import CHAIN_SAMPLES, axis_certificate, axis_samples, cut_distances
from cagegrasp.optimize.pieces import POINTS, REGIONS, numeric_parts

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from cagegrasp.kinematics.soft_sound import Cut

SQRT3 = math.sqrt(3.0)
R_TIE = geo.TIE_TOL / SQRT3  #: the reference's tie tolerance on gap, on r
#: region signs of ``4 [q1 >= 0] + 2 [q2 >= 0] + [q1 + q2 > 0]`` (as :func:`~cagegrasp.optimize.pieces.region_signs`)
REGION_SIGNS = tuple(("+" if c & 4 else "-", "+" if c & 2 else "-", "+" if c & 1 else "-") for c in range(8))
POINT_NAMES = tuple(p for p in POINTS if p != "T2top")
#: per region code, which of ``POINT_NAMES`` bound ``L`` there (``REGIONS[...].side``; the
#: code of ``('-', '-', '+')``, which no pose has, selects none)
SIDE_MASK = np.array([[p in REGIONS[REGION_SIGNS[c]].side if REGION_SIGNS[c] in REGIONS else False
                        for p in POINT_NAMES] for c in range(8)])
_NAMES = np.array(POINT_NAMES, dtype=object)   #: the points' names, indexed by ``peak_index``
_BASE = POINT_NAMES.index("B")


@dataclass(frozen=True)
class FastQuantities(BatchQuantities):
    """The reference's quantities over poses (arrays, mm) plus the structure of each pose."""

    peak: np.ndarray = None   #: name of the maximising point (``"B"`` for the base face)
    soft: np.ndarray = None   #: index of the soft part bounding the room (-1 for the base face)
    signs: list = None        #: region signs per pose
    chain: list = None        #: per pose, the on-axis :class:`~cagegrasp.kinematics.soft_sound.Chain` (if asked)
    region: np.ndarray = None      #: the region signs as 3 bits, ``4 [q1 >= 0] + 2 [q2 >= 0] + [q1 + q2 > 0]``
    peak_index: np.ndarray = None  #: ``peak``'s index in :data:`POINT_NAMES`


def fast_quantities(design: HandDesign, q1_deg: ArrayLike, q2_deg: ArrayLike, foam: ArrayLike,
                    max_strain: float, *, fit_valid_only: bool = False, chains: bool = False,
                    cuts: Sequence[Cut] = (), fit: bool = True) -> FastQuantities:
    """Quantities at 1-D arrays of poses (deg) and foam thicknesses (mm).

    ``fit_valid_only``: the coarse grid of
    :func:`~cagegrasp.optimize.global_search.grid_table`: compute ``R_fit`` and
    ``z_fit`` (the costly part) at the applicable, collision-free poses only,
    NaN at the others (never used), and at the grid's precision
    (:func:`grid_fit_radius`: a lower bound within ~5e-3 mm); the peak and its soft
    room (``h_star``, ``D``, ``a``, ``peak``, ``soft``) at those poses only too (0,
    ``"B"`` and -1 at the others, never used: every reader masks the cells by
    ``applicable & collision_free``); the other quantities are unchanged.
    ``S_axis`` is the chain certificate of
    :func:`~cagegrasp.kinematics.soft_sound.axis_certificate` (an upper bound, exact
    up to 1e-9 mm where the chain is the envelope's), at the valid poses only with
    ``fit_valid_only``, and there read on :data:`GRID_CHAIN_SAMPLES` heights (still
    an upper bound); ``chains``: also each pose's chain; ``cuts``: the largest
    distance of these cuts (``cut_clear``, ``-inf`` without); without ``fit`` (a
    caller that reads the structure and the chains only) ``R_fit`` and ``z_fit`` are
    NaN, not computed (every other output is unchanged: each is computed alone).
    """
    q1 = np.atleast_1d(np.asarray(q1_deg, float)).ravel()
    q2 = np.atleast_1d(np.asarray(q2_deg, float)).ravel()
    q1, q2 = np.broadcast_arrays(q1, q2)
    f = np.broadcast_to(np.asarray(foam, float), q1.shape)
    n = q1.size
    npp = numeric_parts(design, q1, q2)
    pts = npp.pts
    ht, hw = design.half_thickness, 0.5 * design.link_width
    beta2 = q1 + q2
    top = beta2 > 0.0
    r_tip = np.where(top, pts["T2top"][0], pts["T2bot"][0])
    h_open = np.where(top, pts["T2top"][1], pts["T2bot"][1])
    code = 4 * (q1 >= 0) + 2 * (q2 >= 0) + (q1 + q2 > 0)   # the region signs, as 3 bits
    signs = [REGION_SIGNS[c] for c in code.tolist()]
    names = list(POINT_NAMES)
    rmat = stack_rows([pts[p][0] for p in names], n)
    zmat = stack_rows([pts[p][1] for p in names], n)
    mask = SIDE_MASK[code].T   # (names, n): the points of each pose's region
    r_side = np.where(mask, rmat, -np.inf)
    r_max = r_side.max(axis=0)
    L = SQRT3 * r_max - hw
    soft = tuple(rc.with_half_thickness(ht + f) for rc in npp.soft_axes)
    r_eff = ht + (1.0 - max_strain) * f
    eff = tuple(rc.with_half_thickness(np.maximum(ht, r_eff)) for rc in npp.soft_axes)
    min_gap = geo.min_gap(npp.rigid, npp.knuckles, design.link_width, geo.NP) + np.zeros(n)
    min_z = palm_low(npp.rigid, npp.knuckles, soft) + np.zeros(n)
    applicable = in_domain(q1, q2)
    free = collision_free(r_tip, min_gap, min_z)
    S_axis, z_soft = np.full(n, np.nan), np.full(n, np.nan)
    chain = [None] * n if chains else None
    if fit_valid_only:  # the grid: the peak, the soft room, the fit sphere and the certificate
        #                 of the valid poses only (each pose is computed alone)
        h_star, D, a = np.zeros(n), np.zeros(n), np.zeros(n)
        pk, soft_idx = np.full(n, _BASE), np.full(n, -1)
        R_fit, z_fit = np.full(n, np.nan), np.full(n, np.nan)
        idx = np.flatnonzero(applicable & free)
        if idx.size:   # the parts at the valid poses, each field gathered once
            axes = tuple(_take(rc, idx, n) for rc in npp.soft_axes)
            soft_v = tuple(ax.with_half_thickness(_at(rc.ht, idx, n)) for ax, rc in zip(axes, soft))
            eff_v = tuple(ax.with_half_thickness(_at(rc.ht, idx, n)) for ax, rc in zip(axes, eff))
            kn = tuple(_take(dc, idx, n) for dc in npp.knuckles)
            h_star[idx], D[idx], a[idx], pk[idx], soft_idx[idx] = _peak_room(
                mask[:, idx], r_side[:, idx], r_max[idx], zmat[:, idx], soft_v)
            hv = h_open[idx]   # the fit's samples are every other of the certificate's: shared
            shared = axis_samples(hv, soft_v, eff_v, kn, GRID_CHAIN_SAMPLES, GRID_FIT["samples"])
            R_fit[idx], z_fit[idx] = grid_fit_radius(hv, eff_v, kn, shared.fit if shared else None)
            cert = axis_certificate(hv, soft_v, kn, samples=GRID_CHAIN_SAMPLES, chains=chains, shared=shared)
            S_axis[idx], z_soft[idx] = cert.value, cert.height
            if chains:
                for i, c in zip(idx, cert.chains):
                    chain[i] = c
    else:
        h_star, D, a, pk, soft_idx = _peak_room(mask, r_side, r_max, zmat, soft)
        shared = axis_samples(h_open, soft, eff, npp.knuckles, CHAIN_SAMPLES, FIT_FAST["samples"]) if fit else None
        R_fit, z_fit = (fit_radius(h_open, eff, npp.knuckles, shared.fit if shared else None) if fit
                        else (np.full(n, np.nan), np.full(n, np.nan)))
        cert = axis_certificate(h_open, soft, npp.knuckles, chains=chains, shared=shared)
        S_axis, z_soft, chain = cert.value, cert.height, cert.chains
    cut_clear = (cut_distances(cuts, npp.rigid, soft, npp.knuckles, hw).max(axis=0) * np.ones(n)
                 if cuts else np.full(n, -np.inf))
    return FastQuantities(d_tip=SQRT3 * r_tip, h_open=h_open, L=L, h_star=h_star, D=D, a=a,
                          R_fit=R_fit, z_fit=z_fit, min_gap=min_gap, min_z=min_z,
                          applicable=applicable, collision_free=free, S_axis=S_axis,
                          z_soft=z_soft, cut_clear=cut_clear, peak=_NAMES[pk], soft=soft_idx,
                          signs=signs, chain=chain, region=code, peak_index=pk)


def _peak_room(mask: np.ndarray, r_side: np.ndarray, r_max: np.ndarray, zmat: np.ndarray,
               soft: Sequence[geo.Rect]) -> tuple:
    """``(h_star, D, a, peak index, soft index)`` of poses (the columns): among the region's points
    that attain ``r_max`` (to :data:`R_TIE`), the one with the most soft room, the lowest on
    ties (docs/geometry.md section 3, (24)); elementwise over the poses. On many poses
    (:data:`PEAK_SUBSET`) a point tied at some of them only is evaluated at those (the
    others keep their values either way: the same numbers)."""
    n = r_max.size
    best_room = np.full(n, -np.inf)
    h_star, D, a = np.zeros(n), np.zeros(n), np.zeros(n)
    peak = np.full(n, _BASE)   # (an index of POINT_NAMES)
    soft_idx = np.full(n, -1)
    for i, p in enumerate(POINT_NAMES):
        tied = mask[i] & (r_side[i] >= r_max - R_TIE)
        if not tied.any():
            continue
        h = np.zeros(n) if p == "B" else zmat[i]
        if n >= PEAK_SUBSET and not tied.all():   # (the grid: a point is the peak at some cells)
            sel = np.flatnonzero(tied)
            sub, hs = tuple(_take(rc, sel, n) for rc in soft), h[sel]
            los = geo.rects_r_lo(sub, hs)
            room, Dp, ap = geo.soft_room_at(hs, sub, geo.NP, los)
            br = best_room[sel]
            take = (room > br + geo.TIE_TOL) | ((np.abs(room - br) <= geo.TIE_TOL) & (hs < h_star[sel]))
            t = sel[take]
            best_room[t], h_star[t], D[t], a[t], peak[t] = room[take], hs[take], Dp[take], ap[take], i
            if p != "B":
                soft_idx[t] = np.argmin(np.vstack(los), axis=0)[take]
            continue
        los = geo.rects_r_lo(soft, h)
        room, Dp, ap = geo.soft_room_at(h, soft, geo.NP, los)
        take = tied & ((room > best_room + geo.TIE_TOL)
                       | ((np.abs(room - best_room) <= geo.TIE_TOL) & (h < h_star)))
        best_room = np.where(take, room, best_room)
        h_star, D, a = np.where(take, h, h_star), np.where(take, Dp, D), np.where(take, ap, a)
        peak = np.where(take, i, peak)
        if p != "B":
            soft_idx = np.where(take, np.argmin(np.vstack(los), axis=0), soft_idx)
    return h_star, D, a, peak, soft_idx


#: Poses from which :func:`_peak_room` evaluates a point at the poses where it is tied only
PEAK_SUBSET = 64


def _at(v, idx, n):
    """A per-pose value (a scalar or ``n`` entries) at poses ``idx`` of ``n``."""
    v = np.asarray(v, float)
    return v[idx] if v.shape == (n,) else np.broadcast_to(v, (n,))[idx]


def _take(part, idx, n):
    """A part (:class:`~cagegrasp.kinematics.geometry.Rect` or ``Disc``) at poses ``idx`` of ``n``."""
    return dataclasses.replace(part, **{f.name: _at(getattr(part, f.name), idx, n) for f in dataclasses.fields(part)})


#: Heights at which the coarse grid reads each cell's on-axis envelope (``S_axis``;
#: :data:`~cagegrasp.kinematics.soft_sound.CHAIN_SAMPLES` elsewhere). The chain
#: certificate is an upper bound of ``S_axis`` whatever the samples (a piece they miss
#: only makes it conservative), so the grid's soft margins stay lower bounds, as the
#: capped search needs (:func:`~cagegrasp.optimize.optimizer.side_cap`); fewer samples
#: only rank the starts by more conservative values. Half the default's heights halve
#: the certificate's cost on the grid. Over 149 requests of both bundled designs the
#: answers were those of 129 samples (every margin within 3e-12 mm); the starts changed in
#: a few capped searches (compact_gripper at 20 mm: 96 -> 50 iterations). With 33 samples
#: a start of compact_gripper at 18-22 mm led to a worse tie-break.
GRID_CHAIN_SAMPLES = 65

#: the fast evaluator's settings of :func:`~cagegrasp.kinematics.fit.fit_radius_numeric`
#: (also those of :mod:`cagegrasp.optimize.pose_function`'s unrolled copy)
FIT_FAST = {"samples": 129, "refine": 2, "points": 17, "levels": 6}


def fit_radius(h_open: np.ndarray, effective: Sequence[geo.Rect], knuckles: Sequence[geo.Disc],
               sampled: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``R_fit`` and its height (mm): :func:`cagegrasp.kinematics.fit.fit_radius_numeric`
    at the fast evaluator's precision (2 brackets, 6 levels of 17 points: ~1e-7 mm);
    ``sampled``: its clearance at the samples, if the caller has it."""
    return fit_radius_numeric(h_open, effective, knuckles, **FIT_FAST, sampled=sampled)


#: the coarse grid's settings of :func:`~cagegrasp.kinematics.fit.fit_radius_numeric`
GRID_FIT = {"samples": 33, "refine": 2, "points": 9, "levels": 4}


def grid_fit_radius(h_open: np.ndarray, effective: Sequence[geo.Rect], knuckles: Sequence[geo.Disc],
                    sampled: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``R_fit`` and its height (mm) for the coarse grid's ranking of starts.

    :func:`~cagegrasp.kinematics.fit.fit_radius_numeric` with 33 samples and 4
    levels of 9 points around the 2 best local maxima: every value is a lower
    bound of ``R_fit`` (an evaluated height); the final brackets are
    ``h_open / 32 / 4^4`` wide, below 5e-3 mm off on the bundled designs (the
    NLP starts from these cells and finds the exact value itself). A third of
    :func:`fit_radius`'s cost. ``sampled``: as :func:`fit_radius`.
    """
    return fit_radius_numeric(h_open, effective, knuckles, **GRID_FIT, sampled=sampled)
