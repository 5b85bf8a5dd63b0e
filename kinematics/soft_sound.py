"""The sound soft condition ``soft_sound``: the room the soft parts leave, over the whole cage (mm).

docs/geometry.md section 4, "A sound soft condition". A caged ball of radius
``R`` is grasped exactly when no centre in the cage pocket is at a distance of at
least ``R`` from every rigid and soft body (the exact check's ``soft_sup < R``).
Condition (24) looks at one height, ``h_star``; elsewhere in the cage the soft
parts can leave more room.

**The on-axis clearance** ``S_axis = max_{0 <= z <= h_open} c(z)`` with
``c(z) = min(z, sd((0, z), soft_k), |(0, z) - K_j| - t/2)``: the largest ball
centred on the hand axis, anywhere between the palm and the tip opening, clear
of the palm, of every soft part (the cylinder of radius ``t/2 + foam`` about a
link's axis, which contains its cuboid's flexion-plane section) and of the
knuckles. For a centre on the axis the nearest point of a finger lies in its
flexion plane (each body is convex and symmetric about that plane), so these
are 2-D distances, and by symmetry one finger gives all three. ``S_axis`` is at
most the exact ``soft_sup`` wherever the axis segment lies in the cage pocket,
so ``soft_sound = R_min - S_axis > 0`` is necessary for a grasp of ``R_min``;
it is not sufficient by itself (a pocket may open off the axis), which is why
the optimiser certifies its answer with the exact check and turns the check's
witness into a cut (below). Numerically it is the fit sphere's maximiser
(:func:`cagegrasp.kinematics.fit.fit_radius_numeric`) on the soft bodies.

**A smooth, exact certificate for the NLP** (:func:`axis_distances`, the
*chain*). Each ``d_b(z)`` is a distance to a convex set along a line, hence
convex in ``z``, so ``{z : d_b(z) <= X}`` is an interval ``I_b``. Then
``max_z c(z) <= X`` iff ``[0, h_open]`` is covered by the intervals. If a
chain of bodies ``b_0 = palm, b_1, ..., b_k`` and heights ``0 <= z_1 <= ... <=
z_k`` satisfy ``d_{b_{i-1}}(z_i) <= X``, ``d_{b_i}(z_i) <= X`` and
``d_{b_k}(h_open) <= X``, consecutive intervals overlap at increasing points,
so ``[0, z_1] in I_palm``, ``[z_i, z_{i+1}] in I_{b_i}`` and ``[z_k, h_open] in
I_{b_k}``: every row is smooth (outside the bodies the distances are C1) and
together they prove ``S_axis <= X``. With the chain of the lower envelope of
the ``d_b`` (:func:`axis_chain`) and the ``z_i`` at its crossings the rows are
also necessary: the certificate is exact.

**Cuts from the exact check's witness.** Where the exact check refutes (or
cannot decide) a grasp, it returns a centre ``p`` in the cage pocket clear of
every body by ``soft_sup``. The row ``d_b(p) <= X`` for the body ``b`` nearest
to ``p`` (a 3-D distance, :func:`body_distances_3d`, in the frame of the
finger that owns ``b``) is sufficient for ``min_b d_b(p) <= X``: the ball at
``p`` is pressed by a soft part. The optimiser solves again with the cut until
the exact check certifies the answer (docs/geometry.md section 5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import numpy as np

from cagegrasp.kinematics.backend import NP, stack_rows
from cagegrasp.kinematics.fit import axis_rect_distance, axis_rect_rows, rect_signed_distance
from cagegrasp.kinematics.geometry import Disc, Rect
from cagegrasp.tolerances import FALSI_DEN_EPS

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from cagegrasp.kinematics.backend import Ops, Value

#: The bodies an on-axis centre can be nearest to, in the order of :func:`axis_distances`.
AXIS_BODIES = ("palm", "soft0", "soft1", "soft2", "knuckle1", "knuckle2")
#: The bodies of one finger (and the palm) in the order of :func:`body_distances_3d`.
BODIES_3D = ("palm", "soft0", "soft1", "soft2", "link0", "link1", "link2", "knuckle1", "knuckle2")
#: Crossings a chain may have (the NLP has this many height variables).
MAX_CROSSINGS = 8
#: Heights sampled to read the lower envelope's chain (its pieces are found to
#: about ``h_open / CHAIN_SAMPLES``; a missed short piece makes the chain
#: conservative, never unsound).
CHAIN_SAMPLES = 129
#: Regula-falsi steps locating a crossing (the bracket is kept, so the certificate is
#: rigorous whatever the count; with piecewise linear or circular distances a few steps
#: reach 1e-9 mm, checked against the sampled maximiser in the tests).
CROSSING_STEPS = 10
FINGER_AZIMUTHS = tuple(2.0 * math.pi * i / 3.0 for i in range(3))


def axis_distances(z: Value, soft: Sequence[Rect], knuckles: Sequence[Disc], ops: Ops) -> list:
    """``[d_b(z) for b in AXIS_BODIES]`` (mm): the clearance of the axis point ``(0, z)``.

    ``soft``: the three soft rectangles (half thickness ``t/2 + foam``);
    ``knuckles``: the knuckle discs (radius ``t/2``). Backend-neutral (``ops``).
    """
    out = [z]
    for rc in soft:
        out.append(rect_signed_distance(0.0 * z, z, rc, ops))
    for dc in knuckles:
        out.append(ops.sqrt_nonneg(dc.cr ** 2 + (z - dc.cz) ** 2) - dc.radius)
    return out


@dataclass(frozen=True)
class Chain:
    """The lower envelope of the on-axis distances at one pose.

    ``bodies``: indices into :data:`AXIS_BODIES`, from ``z = 0`` up (the palm, unless a
    soft part reaches below the palm plane's level there);
    ``heights``: the crossings between consecutive bodies (mm), one fewer.
    """

    bodies: tuple[int, ...]
    heights: tuple[float, ...]


def _body_rows(zs: np.ndarray, soft: Sequence[Rect], knuckles: Sequence[Disc]):
    """Each body's ``axis_distances`` at heights ``zs`` ``(samples, n)``, in the order of
    :data:`AXIS_BODIES` (one ``(samples, n)`` array at a time; the palm's is ``zs``
    itself): the soft parts by :func:`~cagegrasp.kinematics.fit.axis_rect_distance` (the
    axis point's ``r = 0`` terms once per pose, the rest in place: the numbers of
    :func:`~cagegrasp.kinematics.fit.rect_signed_distance`)."""
    yield zs
    for rc in soft:
        yield axis_rect_distance(zs, rc.cz, rc.az, rc.nz, rc.hs, rc.ht, (0.0 - rc.cr) * rc.ar,
                                 (0.0 - rc.cr) * rc.nr)
    for dc in knuckles:
        yield _disc_row(zs, dc.cz, dc.cr ** 2, dc.radius)


def _disc_row(z: np.ndarray, cz, cr2, radius) -> np.ndarray:
    """A knuckle's ``axis_distances`` entry ``sqrt(c_r^2 + (z - c_z)^2) - radius`` at heights
    ``z`` (the same numbers, in place on ``z - c_z``; ``cr2 = c_r^2``)."""
    t = z - cz
    t *= t
    t += cr2
    np.sqrt(t, out=t)
    t -= radius
    return t


@dataclass(frozen=True)
class AxisSamples:
    """The on-axis distances at the certificate's sample heights, shared with the fit sphere
    (:func:`axis_samples`): ``rows``, :func:`_body_rows` at ``samples`` heights;
    ``fit``, ``fit_clearance`` of the effective bodies at ``fit_samples`` heights."""

    samples: int
    rows: list
    fit_samples: int
    fit: np.ndarray


def axis_samples(h_open: np.ndarray, soft: Sequence[Rect], effective: Sequence[Rect],
                 knuckles: Sequence[Disc], samples: int, fit_samples: int) -> AxisSamples | None:
    """The certificate's body rows and the fit's sampled clearance in one pass (mm), or
    ``None`` where they cannot share it.

    The soft parts and the effective bodies are rectangles about the same link axes (their
    fields the same arrays; only the half thickness differs), the knuckles and the palm are
    the same, and the fit's heights ``linspace(0, 1, fit_samples) h_open`` are every
    ``(samples - 1) / (fit_samples - 1)``-th of the certificate's (the same numbers): so
    the terms that do not depend on the half thickness (:func:`~cagegrasp.kinematics.fit.axis_rect_rows`)
    and the knuckles' rows are computed once. Each number is the one
    :func:`_body_rows` and :func:`~cagegrasp.kinematics.fit.fit_clearance` give (the fit's
    minimum over the bodies taken in its order), for
    :func:`axis_certificate` (``rows``) and
    :func:`~cagegrasp.kinematics.fit.fit_radius_numeric` (``sampled``).
    """
    h = np.atleast_1d(np.asarray(h_open, float)).ravel()
    if h.shape != np.shape(h_open) or len(soft) != len(effective) or fit_samples < 2 \
            or (samples - 1) % (fit_samples - 1):
        return None
    fields = ("cr", "cz", "ar", "az", "nr", "nz", "hs")
    if any(getattr(a, f) is not getattr(b, f) for a, b in zip(soft, effective) for f in fields):
        return None
    lin = np.linspace(0.0, 1.0, samples)
    every = (samples - 1) // (fit_samples - 1)
    if lin[::every].tobytes() != np.linspace(0.0, 1.0, fit_samples).tobytes():
        return None
    zs = lin[:, None] * h[None, :]
    sub = slice(None, None, every)
    rows, fit = [zs], None
    for rc, ef in zip(soft, effective):
        d_eff, d_soft = axis_rect_rows(zs, rc.cz, rc.az, rc.nz, rc.hs, (0.0 - rc.cr) * rc.ar,
                                       (0.0 - rc.cr) * rc.nr, ((ef.ht, sub), (rc.ht, slice(None))))
        rows.append(d_soft)
        fit = d_eff if fit is None else np.minimum(fit, d_eff)
    kn = None
    for dc in knuckles:
        t = _disc_row(zs, dc.cz, dc.cr ** 2, dc.radius)
        rows.append(t)
        kn = t[sub] if kn is None else np.minimum(kn, t[sub])
    z_fit = zs[sub]
    if fit is None:
        fit = z_fit if kn is None else np.minimum(z_fit, kn)
    else:
        fit = np.minimum(z_fit, fit if kn is None else np.minimum(fit, kn))
    return AxisSamples(samples, rows, fit_samples, fit)


def _sampled_distances(zs: np.ndarray, soft: Sequence[Rect], knuckles: Sequence[Disc]) -> np.ndarray:
    """``np.stack(axis_distances(zs, soft, knuckles, NP))`` for heights ``zs`` of shape
    ``(samples, n)``: the ``(bodies, samples, n)`` array of :func:`_body_rows`."""
    d = np.empty((1 + len(soft) + len(knuckles),) + zs.shape)
    for k, row in enumerate(_body_rows(zs, soft, knuckles)):
        d[k] = row
    return d


def _first_argmin(d: np.ndarray) -> np.ndarray:
    """``np.argmin(d, axis=0)`` by a running comparison (the first minimum, as argmin);
    argmin itself where a NaN occurs (argmin's NaN rule)."""
    lab = np.zeros(d.shape[1:], dtype=np.intp)
    cur = d[0].copy()
    for b in range(1, d.shape[0]):
        lab[d[b] < cur] = b
        np.minimum(cur, d[b], out=cur)
    return np.argmin(d, axis=0) if np.isnan(cur).any() else lab


def _envelope(zs: np.ndarray, soft: Sequence[Rect], knuckles: Sequence[Disc],
              rows: list | None = None) -> tuple:
    """``(lab, ends)``: ``_first_argmin(_sampled_distances(zs, ...))`` and the distances at
    the first and the last height, ``(bodies, 2, n)``, by one pass over the bodies' rows
    (:func:`_body_rows`, the running comparison of :func:`_first_argmin`), without keeping
    the ``(bodies, samples, n)`` array; where a NaN occurs, from that array. ``rows``: the
    bodies' rows if the caller has them (:func:`axis_samples`)."""
    rows = iter(rows) if rows is not None else _body_rows(zs, soft, knuckles)
    cur = next(rows).copy()
    ends = [cur[[0, -1]]]
    lab = np.zeros(zs.shape, dtype=np.intp)
    for b, row in enumerate(rows, start=1):
        ends.append(row[[0, -1]])
        lab[row < cur] = b
        np.minimum(cur, row, out=cur)
    if np.isnan(cur).any():
        d = _sampled_distances(zs, soft, knuckles)
        return np.argmin(d, axis=0), d[:, [0, -1]]
    return lab, np.stack(ends)


def _pair_distances(a: np.ndarray, b: np.ndarray, poses: np.ndarray, n: int,
                    soft: Sequence[Rect], knuckles: Sequence[Disc]):
    """``diff(z) -> (d_a(z), d_b(z))``: the distances of two bodies per crossing (mm).

    Crossing ``m`` is at pose ``poses[m]`` between bodies ``a[m]`` and ``b[m]``
    (indices into :data:`AXIS_BODIES`); ``z`` holds one height per crossing, never
    negative. The same numbers as ``np.stack(axis_distances(z, parts at poses, NP))[a, m]``
    (and ``[b, m]``), for these two bodies only, by the in-place operations of
    :func:`_body_rows` (those of :func:`axis_distances` for ``z >= 0``): each crossing's
    parts are gathered once (the regula falsi evaluates them at twelve heights) into one
    rectangle and one disc of arrays, the rectangles' ``r = 0`` terms computed once, and
    the bodies of each kind (palm, soft rectangle, knuckle) are computed together.
    """
    m = a.size
    body = np.concatenate([a, b])
    pose = np.concatenate([poses, poses])
    n_soft = len(soft)
    palm = np.flatnonzero(body == 0)
    rect = np.flatnonzero((body >= 1) & (body <= n_soft))
    disc = np.flatnonzero(body > n_soft)
    palm_z, rect_z, disc_z = palm % m, rect % m, disc % m   # their heights' entries of ``z``

    def gather(parts, which, idx, fields):  # field arrays of the parts ``which`` at poses ``idx``
        return [stack_rows([getattr(p, f) for p in parts], n)[which, idx] for f in fields]

    cr, cz, ar, az, nr, nz, hs, ht = gather(soft, body[rect] - 1, pose[rect],
                                            ("cr", "cz", "ar", "az", "nr", "nz", "hs", "ht"))
    c_s, c_t = (0.0 - cr) * ar, (0.0 - cr) * nr
    kr, kz, rad = gather(knuckles, body[disc] - 1 - n_soft, pose[disc], ("cr", "cz", "radius"))
    kr2 = kr ** 2

    def diff(z):
        out = np.empty(2 * m)
        out[palm] = z[palm_z]
        out[rect] = axis_rect_distance(z[rect_z], cz, az, nz, hs, ht, c_s, c_t)
        out[disc] = _disc_row(z[disc_z], kz, kr2, rad)
        return out[:m], out[m:]

    return diff


#: Crossings below which the regula falsi never compacts its set (:func:`_locate_crossings`:
#: gathering the parts again costs more than the steps it saves on a few crossings).
COMPACT_MIN = 64


def _locate_crossings(lo: np.ndarray, hi: np.ndarray, diff, pair) -> np.ndarray:
    """The best height of each crossing bracketed by ``[lo, hi]``: regula falsi, Illinois
    variant (:data:`CROSSING_STEPS`; the bracket is kept), on ``diff`` (the crossings'
    :func:`_pair_distances`); ``pair(sel)`` is that of the crossings ``sel``.

    Each crossing keeps the evaluated height of smallest ``|d_a - d_b|`` (the first one
    on ties). One that has reached ``|d_a - d_b| = 0`` can never improve (no value is
    below 0): its height is final, so it is dropped from the later steps, all at once
    when none is left, and from a set of :data:`COMPACT_MIN` or more when at most half of
    it is still improving (its parts gathered again by ``pair``). The others take the
    same steps as before, so every height is the same.
    """
    da, db = diff(lo)
    f_lo = da - db               # d_a - d_b at lo (a the nearer: <= 0)
    da, db = diff(hi)
    f_hi = da - db
    z_best = np.where(np.abs(f_lo) <= np.abs(f_hi), lo, hi)
    f_best = np.minimum(np.abs(f_lo), np.abs(f_hi))
    z_out, act = z_best.copy(), np.arange(lo.size)
    for _ in range(CROSSING_STEPS):
        live = f_best != 0.0     # (NaN stays)
        if not live.all():
            k = int(np.count_nonzero(live))
            if k == 0:
                break
            if act.size >= COMPACT_MIN and 2 * k <= act.size:
                z_out[act] = z_best
                keep = np.flatnonzero(live)
                act = act[keep]
                lo, hi, f_lo, f_hi, z_best, f_best = (v[keep] for v in (lo, hi, f_lo, f_hi, z_best, f_best))
                diff = pair(act)
        den = f_hi - f_lo
        t = np.where(np.abs(den) > FALSI_DEN_EPS, f_lo / np.where(den == 0.0, 1.0, den), -0.5)
        mid = lo - np.clip(t, -1.0, 0.0) * (hi - lo)
        da, db = diff(mid)
        f_m = da - db
        af = np.abs(f_m)
        better = af < f_best
        z_best, f_best = np.where(better, mid, z_best), np.where(better, af, f_best)
        left = f_m * f_lo > 0.0  # same side as lo: the root is in [mid, hi]
        f_hi = np.where(left, 0.5 * f_hi, f_m)
        f_lo = np.where(left, f_m, 0.5 * f_lo)
        lo, hi = np.where(left, mid, lo), np.where(left, hi, mid)
    z_out[act] = z_best
    return z_out


@dataclass(frozen=True)
class AxisCertificate:
    """``S_axis`` at many poses (mm) with the chains that prove it (:func:`axis_certificate`).

    ``value``: a rigorous upper bound of ``S_axis`` (equal to it up to the
    bisection's 1e-9 mm where the chain is the envelope's); ``height``: where the
    bound is reached; ``chains``: per pose, when asked for.
    """

    value: np.ndarray
    height: np.ndarray
    chains: list | None


def axis_certificate(h_open: ArrayLike, soft: Sequence[Rect], knuckles: Sequence[Disc], *,
                     samples: int = CHAIN_SAMPLES, chains: bool = False,
                     shared: AxisSamples | None = None) -> AxisCertificate:
    """``S_axis`` from the lower envelope's chain (module docstring), vectorised over poses.

    The envelope is read on ``samples`` heights of ``[0, h_open]``; every change of
    the nearest body is a crossing, bracketed by two samples and located by
    regula falsi on ``d_a - d_b`` (:data:`CROSSING_STEPS`). The value
    ``max(d_{b_0}(0), max_i max(d_{b_{i-1}}(z_i), d_{b_i}(z_i)), d_{b_k}(h_open))``
    is an upper bound of ``S_axis`` for any increasing heights ``z_i`` (the chain
    certificate: the crossings' precision only makes it tight), and equals it when
    the samples saw every piece of the envelope. ``shared``: :func:`axis_samples` of these
    heights and parts (its rows are the envelope's; the same numbers).
    """
    h = np.atleast_1d(np.asarray(h_open, float)).ravel()
    n = h.size
    zs = np.linspace(0.0, 1.0, samples)[:, None] * h[None, :]
    rows = shared.rows if shared is not None and shared.samples == samples else None
    lab, ends = _envelope(zs, soft, knuckles, rows)   # (samples, n), (bodies, 2, n)
    cols = np.arange(n)
    first, last = lab[0], lab[-1]
    value = ends[first, 0, cols]
    height = np.zeros(n)
    top = ends[last, 1, cols]
    take = top > value
    value, height = np.where(take, top, value), np.where(take, h, height)
    si, sj = np.nonzero(lab[1:] != lab[:-1])
    if si.size:
        a, b = lab[si, sj], lab[si + 1, sj]
        lo, hi = zs[si, sj], zs[si + 1, sj]
        diff = _pair_distances(a, b, sj, n, soft, knuckles)
        z_best = _locate_crossings(lo, hi, diff, lambda sel: _pair_distances(a[sel], b[sel], sj[sel], n,
                                                                               soft, knuckles))
        # any height serves the certificate (both bodies within X there): the best estimate
        da, db = diff(z_best)
        cross = np.maximum(da, db)
        zc = z_best
        best = np.full(n, -np.inf)
        np.maximum.at(best, sj, cross)
        # per pose whose best crossing beats the ends, the height of its first crossing
        # (in the order of (si, sj)) that attains that best
        win = np.flatnonzero(cross == best[sj])
        poses, firsts = np.unique(sj[win], return_index=True)
        up = best[poses] > value[poses]
        height[poses[up]] = zc[win[firsts[up]]]
        value = np.maximum(value, best)
    out_chains = None
    if chains:
        out_chains = []
        for j in range(n):
            sel = sj == j
            bodies = [int(first[j])] + [int(v) for v in (lab[si[sel] + 1, j])]
            hs = [float(v) for v in (zc[sel] if si.size else [])]
            out_chains.append(Chain(tuple(bodies[:MAX_CROSSINGS + 1]), tuple(hs[:MAX_CROSSINGS])))
    return AxisCertificate(value, height, out_chains)


# ------------------------------------------------------------------ 3-D distances (cuts)
def _sd_box(qx, qy, qz, ops):
    """Signed distance of a box from the per-axis excesses ``|p_i| - half_i``."""
    out = ops.sqrt(ops.fmax(qx, 0.0) ** 2 + ops.fmax(qy, 0.0) ** 2 + ops.fmax(qz, 0.0) ** 2)
    return out + ops.fmin(ops.fmax(qx, ops.fmax(qy, qz)), 0.0)


def _sd_cylinder(radial_excess, along_excess, ops):
    """Signed distance of a finite cylinder from ``radial - r`` and ``|s| - half_length``."""
    out = ops.sqrt(ops.fmax(radial_excess, 0.0) ** 2 + ops.fmax(along_excess, 0.0) ** 2)
    return out + ops.fmin(ops.fmax(radial_excess, along_excess), 0.0)


def body_distances_3d(x: Value, y: Value, z: Value, rigid: Sequence[Rect], soft: Sequence[Rect],
                      knuckles: Sequence[Disc], half_width: Value, ops: Ops) -> list:
    """``[d_b(p) for b in BODIES_3D]`` (mm) of a point ``p = (x, y, z)`` in finger 0's frame.

    Finger 0's frame: ``x`` along its radial direction ``e_r``, ``y`` along ``e_t``
    (the joint axes), ``z`` the palm normal. A link's cuboid is its flexion-plane
    rectangle extruded by ``+-half_width`` along ``y``; its soft part the cylinder
    of radius ``soft[k].ht`` about the link axis; a knuckle the cylinder of
    radius ``disc.radius`` and half length ``half_width`` along ``y``. The palm
    term is ``z`` (the pocket lies within the palm plate's radius).
    """
    out = [z]
    for rc in soft:
        dr, dz = x - rc.cr, z - rc.cz
        s = dr * rc.ar + dz * rc.az
        t = dr * rc.nr + dz * rc.nz
        out.append(_sd_cylinder(ops.sqrt(t * t + y * y) - rc.ht, ops.fabs(s) - rc.hs, ops))
    for rc in rigid:
        dr, dz = x - rc.cr, z - rc.cz
        s = dr * rc.ar + dz * rc.az
        t = dr * rc.nr + dz * rc.nz
        out.append(_sd_box(ops.fabs(s) - rc.hs, ops.fabs(t) - rc.ht, ops.fabs(y) - half_width, ops))
    for dc in knuckles:
        radial = ops.sqrt((x - dc.cr) ** 2 + (z - dc.cz) ** 2)
        out.append(_sd_cylinder(radial - dc.radius, ops.fabs(y) - half_width, ops))
    return out


def to_finger_frame(point: Sequence[float], finger: int) -> np.ndarray:
    """A hand-frame point (mm) in finger ``finger``'s frame ``(x along e_r, y along e_t, z)``."""
    phi = FINGER_AZIMUTHS[finger]
    px, py, pz = (float(v) for v in point)
    c, s = math.cos(phi), math.sin(phi)
    return np.array([c * px + s * py, -s * px + c * py, pz])


@dataclass(frozen=True)
class Cut:
    """A cut from the exact check's witness: ``d_body(point) <= R_min - m`` (mm).

    ``point``: the centre in the frame of the finger that owns ``body`` (an
    index into :data:`BODIES_3D`); ``hand_point``: the same centre in the hand
    frame, as the exact check reported it.
    """

    point: tuple[float, float, float]
    body: int
    hand_point: tuple[float, float, float]

    def to_json(self) -> dict:
        return {"point": list(self.hand_point), "body": BODIES_3D[self.body]}


def nearest_cut(point: Sequence[float], rigid: Sequence[Rect], soft: Sequence[Rect],
                knuckles: Sequence[Disc], half_width: float) -> tuple[Cut, float]:
    """The cut at a hand-frame point: its nearest body over the three fingers, and that distance.

    The parts are finger 0's at one pose (numpy scalars or length-1 arrays).
    """
    best = None
    for i in range(3):
        p = to_finger_frame(point, i)
        ds = [float(np.ravel(v)[0]) for v in body_distances_3d(p[0], p[1], p[2], rigid, soft,
                                                                knuckles, half_width, NP)]
        b = int(np.argmin(ds))
        if best is None or ds[b] < best[1]:
            best = (Cut(tuple(float(v) for v in p), b, tuple(float(v) for v in point)), ds[b])
    return best


def cut_distances(cuts: Sequence[Cut], rigid: Sequence[Rect], soft: Sequence[Rect],
                  knuckles: Sequence[Disc], half_width: float) -> np.ndarray:
    """``d_body(point)`` of each cut at numpy parts of any number of poses: ``(len(cuts), n)``."""
    rows = []
    for c in cuts:
        ds = body_distances_3d(c.point[0], c.point[1], c.point[2], rigid, soft, knuckles,
                               half_width, NP)
        rows.append(np.atleast_1d(np.asarray(ds[c.body], float)).ravel())
    return np.vstack(rows) if rows else np.zeros((0, 1))
