"""The smooth pieces of the hand's quantities, and the regions where each is exact.

docs/geometry.md section 3 defines ``L``, ``h_star``, ``r_tip`` and ``R_fit`` with
maxima and minima over finitely many candidates. For this hand (base link
vertical, every ``|beta| <= 80 deg``) the candidates are few and have names.

**The left boundary.** In a finger's flexion plane the rigid union's innermost
boundary ``r_in(h)`` consists only of the links' inner faces (lines) and the
knuckles' inner arcs: a link's top and bottom edges are diameters of the
knuckle discs, so never further in. A face of link ``k`` runs from
``T_k^bot = J_k - ht n_k`` to ``T_k^top = J_{k+1} - ht n_k``; both lie on the knuckle
circles (the faces are tangent to them). At a joint with bend ``q_j``:

* closing (``q_j >= 0``): the faces cross at ``X_j = J_j - ht (n_{j-1} + n_j) /
  (1 + n_{j-1} . n_j)`` (the meeting point of two tangents of a circle) and the
  knuckle adds nothing on the axis side;
* opening (``q_j <= 0``): the knuckle's inner arc joins ``T_{j-1}^top`` to
  ``T_j^bot``; it is convex in ``h``, so its maximum is at those ends.

A face is linear in ``h``, so ``max r_in`` over ``[0, h_open]`` is reached at a
named point. Which points can be the maximum depends only on the signs of
``q1``, ``q2`` and ``beta2 = q1 + q2`` (:data:`REGIONS`); ``B = (rho0 - ht, l0)``
(the vertical base face, where ``gap = L_base`` for every pose) is always one.
``F`` is face 1 at the height ``h_open`` when ``beta2 < 0`` cuts the interval
inside the joint-2 crossing. So in each region
``L = sqrt(3) max_P r(P) - w/2`` is a maximum of smooth functions: an upper
bound on it is a conjunction of smooth constraints (one per point).

**The tip** is link 2's inner-face corner nearest the axis: ``T_2^top`` when
``beta2 > 0``, ``T_2^bot`` when ``beta2 <= 0`` (the tie goes to the lower corner).

**h_star** is the height of the maximising point ``P*`` (the *peak*); for the base
face (``P* = B``) it is any height of ``[0, z(X_1)]``, where the room is that of
the base soft part, ``rho0 - r_soft``, at most.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from cagegrasp.design.hand import HandDesign
from cagegrasp.kinematics.geometry import Disc, Rect
from cagegrasp.kinematics.parametric import Structure, design_vector, parametric_parts, template_key
from cagegrasp.units import deg_to_rad

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from cagegrasp.kinematics.backend import Value
    from cagegrasp.kinematics.hand_model import Parts
    from cagegrasp.kinematics.parametric import ScalarSymbols

SQRT3 = math.sqrt(3.0)
#: Named candidate points of the left boundary (see the module docstring).
POINTS = ("B", "T1bot", "T1top", "T2bot", "X2", "F", "T2top")
#: Points whose height can be ``h_star`` (all but B, whose ``h_star`` is the base face).
PEAK_POINTS = ("T1bot", "T1top", "T2bot", "X2", "F")


@dataclass(frozen=True)
class Region:
    """A sign pattern of ``(q1, q2, beta2)`` and the points ``max r_in`` can be at.

    Attributes:
        signs: ``'+'`` (``>= 0``; for ``beta2``: ``> 0``) or ``'-'`` (``<= 0``) per quantity.
        side: points whose ``r`` bounds ``L`` in this region (exact there).
        peaks: points that can be the strict maximiser ``P*`` (``B``: the base face).
    """

    signs: tuple[str, str, str]
    side: tuple[str, ...]
    peaks: tuple[str, ...]


REGIONS: dict[tuple[str, str, str], Region] = {r.signs: r for r in (
    Region(("+", "+", "+"), ("B",), ("B",)),
    Region(("+", "+", "-"), ("B",), ("B",)),  # only q1 = q2 = 0: the straight finger
    Region(("+", "-", "+"), ("B", "T1top", "T2bot"), ("B", "T2bot")),
    Region(("+", "-", "-"), ("B", "T1top", "T2bot"), ("B", "T2bot")),
    Region(("-", "+", "+"), ("B", "T1bot", "X2"), ("X2",)),
    Region(("-", "+", "-"), ("B", "T1bot", "F"), ("F",)),
    Region(("-", "-", "-"), ("B", "T1bot", "T1top", "T2bot"), ("T1top", "T2bot")),
)}


@dataclass(frozen=True)
class Mode:
    """A structure of the problem: region, peak point and the soft part bounding the room.

    ``soft`` is the index (0, 1, 2) of the soft cylinder whose section at
    ``h_star`` is innermost (``None`` when the peak is the base face ``B``), for
    the paper's soft condition (24). ``chain``: for the sound soft condition,
    the bodies of the on-axis chain (:class:`~cagegrasp.kinematics.soft_sound.Chain`,
    indices into ``AXIS_BODIES``; ``soft`` is then ``None``); ``None`` for (24).
    """

    signs: tuple[str, str, str]
    peak: str
    soft: int | None
    chain: tuple[int, ...] | None = None

    @property
    def region(self) -> Region:
        return REGIONS[self.signs]


def all_modes() -> list[Mode]:
    """Every mode, in a fixed order."""
    out = []
    for signs, reg in REGIONS.items():
        for peak in reg.peaks:
            out += [Mode(signs, peak, None)] if peak == "B" else [Mode(signs, peak, k) for k in range(3)]
    return out


def inner_corners(rect: Rect) -> tuple[tuple[Value, Value], tuple[Value, Value]]:
    """``(T_bot, T_top)``: the inner-face corners ``c -+ hs a - ht n`` as ``(r, z)`` pairs."""
    c = rect.corners()
    return c[0], c[1]


def points(parts: Parts | NumericParts, design: HandDesign | ScalarSymbols) -> dict[str, tuple]:
    """The named points of :data:`POINTS` as ``(r, z)`` expressions of the parts (mm).

    ``design``: a :class:`HandDesign` or the design scalars as symbols
    (:class:`~cagegrasp.kinematics.parametric.ScalarSymbols`).
    """
    ht = design.half_thickness
    r1, r2 = parts.rigid[1], parts.rigid[2]
    k2 = parts.knuckles[1]
    t1b, t1t = inner_corners(r1)
    t2b, t2t = inner_corners(r2)
    dot = r1.nr * r2.nr + r1.nz * r2.nz
    x2 = (k2.cr - ht * (r1.nr + r2.nr) / (1.0 + dot), k2.cz - ht * (r1.nz + r2.nz) / (1.0 + dot))
    f = (t1b[0] + (t2b[1] - t1b[1]) * r1.ar / r1.az, t2b[1])
    b = (design.finger_base_radius - ht, design.link_lengths[0])
    return {"B": b, "T1bot": t1b, "T1top": t1t, "T2bot": t2b, "X2": x2, "F": f, "T2top": t2t}


# ------------------------------------------------------------------ numeric features
_RECT_FIELDS = ("cr", "cz", "ar", "az", "nr", "nz", "hs")


@functools.lru_cache(maxsize=8)
def _features(st: Structure, design: HandDesign) -> ca.Function:
    q, d, parts, sc = parametric_parts(design)
    outs = []
    for rc in tuple(parts.rigid) + tuple(parts.soft_axes):
        outs += [getattr(rc, k) for k in _RECT_FIELDS]
    for dc in parts.knuckles:
        outs += [dc.cr, dc.cz]
    for _name, (r, z) in points(parts, sc).items():
        outs += [r, z]
    return ca.Function("features", [q, d], [ca.vertcat(*[ca.SX(o) for o in outs])])


def features_function(design: HandDesign) -> ca.Function:
    """``feat(q[2] rad, d) -> vector``: the parts' fields and the named points (mm).

    Built once per hand structure (:mod:`cagegrasp.kinematics.parametric`): a
    design enters as its numeric design vector ``d``.
    """
    return _features(*template_key(design))


@dataclass(frozen=True)
class NumericParts:
    """Numeric parts (mm) at one or many poses, from :func:`features_function`."""

    rigid: tuple[Rect, Rect, Rect]
    soft_axes: tuple[Rect, Rect, Rect]
    knuckles: tuple[Disc, Disc]
    pts: dict[str, tuple[np.ndarray, np.ndarray]]


def numeric_parts(design: HandDesign, q1_deg: ArrayLike, q2_deg: ArrayLike) -> NumericParts:
    """Evaluate the features at arrays of poses (deg); fields are 1-D arrays."""
    q1 = np.atleast_1d(np.asarray(q1_deg, float)).ravel()
    q2 = np.atleast_1d(np.asarray(q2_deg, float)).ravel()
    q1, q2 = np.broadcast_arrays(q1, q2)
    fn, dv = features_function(design), design_vector(design)
    if q1.size > 16:  # a grid repeats each pose once per foam level: evaluate each pose once
        uq, inv = _unique_poses(q1, q2)
        vals = _evaluate_blocks(fn, deg_to_rad(uq), dv)[:, inv.ravel()]
    else:
        vals = _evaluate_map(_mapped(fn, q1.size), deg_to_rad(np.vstack([q1, q2])), dv)
    ht = design.half_thickness
    it = iter(range(vals.shape[0]))
    take = lambda: vals[next(it)]  # noqa: E731
    rects = []
    for _ in range(6):
        f = {k: take() for k in _RECT_FIELDS}
        rects.append(Rect(f["cr"], f["cz"], f["ar"], f["az"], f["nr"], f["nz"], f["hs"], ht))
    discs = tuple(Disc(take(), take(), ht) for _ in range(2))
    pts = {name: (take(), take()) for name in POINTS}
    return NumericParts(tuple(rects[:3]), tuple(rects[3:]), discs, pts)


def _unique_poses(q1: np.ndarray, q2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(np.vstack([q1, q2]), axis=1, return_inverse=True)``: the distinct poses
    ``(2, u)`` and each pose's column. The pairs are sorted as complex numbers (the same
    lexicographic order, a fifth of the time of the axis form); where an angle is NaN or
    a negative zero (which the axis form would merge with ``+0`` under its own rule),
    the axis form itself."""
    if not (np.isfinite(q1).all() and np.isfinite(q2).all()) or np.signbit(q1[q1 == 0.0]).any() \
            or np.signbit(q2[q2 == 0.0]).any():
        return np.unique(np.vstack([q1, q2]), axis=1, return_inverse=True)
    key = np.empty(q1.size, complex)
    key.real, key.imag = q1, q2
    u, inv = np.unique(key, return_inverse=True)
    return np.vstack([u.real, u.imag]), inv


def _evaluate_map(fmap: ca.Function, q: np.ndarray, dv: np.ndarray) -> np.ndarray:
    """``fmap(q, dv)`` as a ``(outputs, n)`` array, through CasADi's buffer interface: the
    same evaluation, without the conversion of a DM result (about 1 ms of the grid's
    1.4 ms call). CasADi's storage is column-major: ``q``'s columns and the result's
    columns are the rows of C-ordered ``(n, .)`` arrays; ``dv`` is repeated per pose."""
    n = q.shape[1]
    args = (np.ascontiguousarray(q.T, dtype=float), np.tile(np.asarray(dv, float), (n, 1)))
    out = np.empty((n, fmap.size1_out(0)))
    buf, run = fmap.buffer()
    for i, a in enumerate(args):
        buf.set_arg(i, memoryview(a))
    buf.set_res(0, memoryview(out))
    run()
    return out.T


#: Poses per evaluation of a large batch (:func:`_evaluate_blocks`)
MAP_BLOCK = 128


def _evaluate_blocks(fn: ca.Function, q: np.ndarray, dv: np.ndarray) -> np.ndarray:
    """:func:`_evaluate_map` of ``fn.map(n)`` for many poses ``q`` ``(2, n)``, by blocks of
    :data:`MAP_BLOCK` through one map per structure (:func:`_block_map`; the last block
    padded with copies of its last pose, dropped after): the same numbers (each column
    is ``fn`` evaluated alone, whatever the map's size), without building a map of the
    batch's own size (about 0.3 ms for a grid's 221 poses, 0.75 ms for 324, every cold
    call, as its size is the design's)."""
    n = q.shape[1]
    fmap = _block_map(fn)
    out = np.empty((fmap.size1_out(0), n))
    for lo in range(0, n, MAP_BLOCK):
        blk = q[:, lo:lo + MAP_BLOCK]
        k = blk.shape[1]
        if k < MAP_BLOCK:
            blk = np.hstack([blk, np.repeat(blk[:, -1:], MAP_BLOCK - k, axis=1)])
        out[:, lo:lo + k] = _evaluate_map(fmap, blk, dv)[:, :k]
    return out


@functools.lru_cache(maxsize=8)
def _block_map(fn: ca.Function) -> ca.Function:
    """``fn.map(MAP_BLOCK)``, kept per features function (per hand structure: it does not
    depend on a design's joint limits, unlike a map of a grid's own size)."""
    return fn.map(MAP_BLOCK)


@functools.lru_cache(maxsize=64)
def _mapped(fn: ca.Function, n: int) -> ca.Function:
    """``fn.map(n)`` (kept: building a map costs more than evaluating a small one); ``d``
    is broadcast."""
    return fn.map(n)


def region_signs(q1_deg: float, q2_deg: float) -> tuple[str, str, str]:
    """The region of a pose (deg): zero angles count as ``'+'``, ``beta2 = 0`` as ``'-'``."""
    return ("+" if q1_deg >= 0 else "-", "+" if q2_deg >= 0 else "-",
            "+" if q1_deg + q2_deg > 0 else "-")
