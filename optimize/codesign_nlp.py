"""The co-design NLP: the rows of :mod:`~cagegrasp.optimize.nlp` for K object ranges, with the
design vector as variables (CasADi + IPOPT, built once per hand structure and K).

Variables ``y`` (mm; angles in rad)::

    V (7: rho0, l0, l1, l2, thickness, width, foam), t, R (2K: R_min_k, R_max_k),
    then per range k: q1_k, q2_k and the auxiliaries of the single-range NLP (all but q, foam, m)

Each range's rows are the single-range NLP's rows
(:func:`cagegrasp.optimize.nlp._problem`, a CasADi Function of ``x`` and
``[p; d]``; the condition, ``sound`` or ``paper``, is the range's mode: which
soft rows its bounds switch on) evaluated at ``x_k = (q1_k, q2_k, foam, t, aux_k)``, ``p_k = (R_min_k,
R_max_k, max_strain, w = 1, floors 0)`` and ``d = A V + b``: every margin of
every range is at least ``t``, and ``max t`` is the epigraph of
``max min_k margin_k``. The design vector ``d`` of
:mod:`cagegrasp.kinematics.parametric` (translations and half sizes in metres,
the design scalars in mm) is affine in ``V`` (a translation is a length or
zero, a half size half a length): :func:`design_map` finds ``A`` and ``b`` by
differences of :func:`~cagegrasp.kinematics.parametric.design_vector` and
checks the map at another design. The soft parts' half lengths, bounds of the
single-range NLP, become rows ``|s_j| <= hs_j(V)``. Added rows: the
manufacturing constraints of :mod:`cagegrasp.design.bounds`, ``R_min_k <=
R_max_k``, and for a cover ``R_max_k = R_min_{k+1}`` (contiguous ranges; the
ends are fixed by the bounds of ``R``). Exact derivatives: CasADi's.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from cagegrasp.design.bounds import VECTOR_KEYS, base_vector, design_at
from cagegrasp.design.hand import HandDesign
from cagegrasp.exceptions import SolverError
from cagegrasp.kinematics.parametric import design_vector, template_key
from cagegrasp.optimize.nlp import IPOPT_OPTS, INF, N_P, N_P0, X_NAMES, _problem, build_nlp, mode_bounds
from cagegrasp.optimize.pieces import Mode

N_V = len(VECTOR_KEYS)
N_AUX = len(X_NAMES) - 4   #: the single-range auxiliaries after q1, q2, foam, m
N_X = 2 + N_AUX            #: per-range variables


@functools.lru_cache(maxsize=16)
def design_map(base: HandDesign) -> tuple[np.ndarray, np.ndarray]:
    """``(A, b)`` with ``design_vector(design_at(base, V)) = A V + b`` (module docstring).

    Raises:
        SolverError: the design vector is not affine in ``V`` (another hand structure).
    """
    v0 = np.array(base_vector(base), float)
    d0 = design_vector(design_at(base, v0))
    A = np.empty((d0.size, N_V))
    for j in range(N_V):
        v = v0.copy()
        v[j] += 1.0
        A[:, j] = design_vector(design_at(base, v)) - d0
    b = d0 - A @ v0
    v1 = v0 * np.array([0.9, 1.2, 0.8, 1.1, 0.95, 1.05, 1.0]) + np.array([0, 0, 0, 0, 0, 0, 1.5])
    err = np.abs(design_vector(design_at(base, v1)) - (A @ v1 + b)).max()
    if not err <= 1e-12 * max(1.0, float(np.abs(d0).max())):
        raise SolverError(f"the design vector is not affine in the design keys ({err:.3g})")
    return A, b


@dataclass(frozen=True)
class Layout:
    """Where things are in ``y`` and ``g`` of the K-range NLP."""

    k: int
    n_y: int
    n_g1: int               # rows of one range's block (single-range rows)
    soft_s: tuple           # row index of softpt_s{j} within a block
    block: int              # first row of range blocks
    extra: int              # rows per range after the block: 6 (|s_j| <= hs_j)
    design_rows: int        # first design row (2 rows), then the K - 1 cover rows, then K order rows

    def x_index(self, k: int) -> int:
        return N_V + 1 + 2 * self.k + N_X * k

    def r_index(self, k: int) -> int:
        return N_V + 1 + 2 * k


@functools.lru_cache(maxsize=8)
def _codesign_solver(st, rep: HandDesign, base: HandDesign, k: int, max_iter: int):
    nlp1, rows = _problem(st, rep)
    G = ca.Function("g1", [nlp1["x"], nlp1["p"]], [nlp1["g"]])
    A, b = design_map(base)
    names = [name for name, _, _ in rows]
    soft_s = tuple(names.index(f"softpt_s{j}") for j in range(3))
    n_d = A.shape[0]
    n_refs_start = n_d - 4 - 5 * 8   # refs block (8 objects x 5), then 4 scalars
    hs_rows = [n_refs_start + 5 * (5 + j) + 3 for j in range(3)]   # soft0..2 half_along (m)
    V = ca.SX.sym("V", N_V)
    t = ca.SX.sym("t")
    R = ca.SX.sym("R", 2 * k)
    xs = [ca.SX.sym(f"x{i}", N_X) for i in range(k)]
    ms = ca.SX.sym("ms")
    d = ca.mtimes(ca.DM(A), V) + ca.DM(b)
    hs = [1000.0 * d[i] for i in hs_rows]
    g = []
    for i in range(k):
        x1 = ca.vertcat(xs[i][0], xs[i][1], V[6], t, xs[i][2:])
        p1 = ca.vertcat(R[2 * i], R[2 * i + 1], ms, 1, 1, 1, 1, 0, 0, 0, 0,
                        ca.DM.zeros(N_P - N_P0), d)   # no cut slots
        gi = G(x1, p1)
        g.append(gi)
    for i in range(k):
        for j in range(3):
            s = g[i][soft_s[j]]
            g.append(ca.vertcat(hs[j] - s, hs[j] + s))
    n_g1 = len(rows)
    g.append(ca.vertcat(V[0] - V[4], V[1] - 0.5 * V[4]))
    for i in range(k - 1):
        g.append(R[2 * i + 1] - R[2 * i + 2])
    for i in range(k):
        g.append(R[2 * i + 1] - R[2 * i])
    y = ca.vertcat(V, t, R, *xs)
    nlp = {"x": y, "p": ms, "f": -t, "g": ca.vertcat(*g)}
    opts = dict(IPOPT_OPTS, **{"ipopt.max_iter": max_iter})
    solver = ca.nlpsol("cagegrasp_codesign", "ipopt", nlp, opts)
    lay = Layout(k, int(y.numel()), n_g1, soft_s, 0, 6, k * n_g1 + 6 * k)
    return solver, lay


def codesign_solver(base: HandDesign, k: int, max_iter: int = 300):
    """``(solver, layout)`` of K ranges for the base design's structure (built once per
    process, structure, K and iteration limit)."""
    st, rep = template_key(base)
    return _codesign_solver(st, rep, base, k, max_iter)


@dataclass(frozen=True)
class JointSolution:
    """One solve of the K-range NLP (mm, deg)."""

    v: tuple
    t: float
    ranges: tuple          # ((r_min, r_max), ...)
    poses: tuple           # ((q1, q2), ...) deg
    x: tuple               # the full y
    converged: bool
    status: str
    iterations: int


def solve_joint(base: HandDesign, modes: tuple[Mode, ...], y0, lo, hi, r_lo, r_hi, cover: bool,
                max_strain: float, max_iter: int = 300) -> JointSolution:
    """Solve the K-range NLP in fixed modes from ``y0``.

    ``lo``, ``hi``: the design vector's bounds; ``r_lo``, ``r_hi``: per range the
    bounds ``(min, max)`` of ``R_min`` and of ``R_max`` (equal for given ranges; for a
    cover the ends fixed, the break points within the cover); ``cover``: the
    contiguity rows are equalities.
    """
    k = len(modes)
    solver, lay = codesign_solver(base, k, max_iter)
    nlp1 = build_nlp(base)
    lbx, ubx = np.full(lay.n_y, -INF), np.full(lay.n_y, INF)
    lbx[:N_V], ubx[:N_V] = lo, hi
    for i in range(k):
        j = lay.r_index(i)
        (lbx[j], ubx[j]), (lbx[j + 1], ubx[j + 1]) = r_lo[i], r_hi[i]
    lbg, ubg = [], []
    soft_rows = []
    for i, mode in enumerate(modes):
        lbx1, ubx1, lbg1, ubg1 = mode_bounds(nlp1, mode, (lo[6], hi[6]))
        j = lay.x_index(i)
        lbx[j:j + 2], ubx[j:j + 2] = lbx1[:2], ubx1[:2]
        lbx[j + 2:j + N_X], ubx[j + 2:j + N_X] = lbx1[4:], ubx1[4:]
        for s in lay.soft_s:  # the half lengths are rows of V (below), not bounds
            lbg1[s], ubg1[s] = -INF, INF
        lbg.append(lbg1)
        ubg.append(ubg1)
        soft_rows.append(mode.soft)
    for i in range(k):
        for j in range(3):
            on = soft_rows[i] == j
            lbg.append([0.0 if on else -INF] * 2)
            ubg.append([INF, INF])
    lbg.append([0.0, 0.0])
    ubg.append([INF, INF])
    lbg.append([0.0 if cover else -INF] * (k - 1))
    ubg.append([0.0 if cover else INF] * (k - 1))
    lbg.append([0.0] * k)
    ubg.append([INF] * k)
    lbg, ubg = np.concatenate(lbg), np.concatenate(ubg)
    y0 = np.clip(np.asarray(y0, float), lbx, ubx)
    res = solver(x0=y0, p=max_strain, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    st = solver.stats()
    y = np.asarray(res["x"]).ravel()
    ok = bool(st.get("success", False))
    status = str(st.get("return_status", "unknown"))
    if ok:  # the solver's claim is checked: rows within tolerance
        gv = np.asarray(res["g"]).ravel()
        viol = max(float(np.max(lbg - gv, initial=0.0)), float(np.max(gv - ubg, initial=0.0)))
        ok = viol <= 1e-6
        status = status if ok else f"{status} (constraint violation {viol:.2e})"
    ranges = tuple((float(y[lay.r_index(i)]), float(y[lay.r_index(i) + 1])) for i in range(k))
    poses = tuple((float(np.degrees(y[lay.x_index(i)])), float(np.degrees(y[lay.x_index(i) + 1])))
                  for i in range(k))
    return JointSolution(tuple(float(v) for v in y[:N_V]), float(y[N_V]), ranges, poses,
                         tuple(y.tolist()), ok, status, int(st.get("iter_count", 0)))


def pack_start(v, t: float, ranges, xs) -> np.ndarray:
    """``y0`` from a design vector, ``t``, the ranges and per range the single-range ``x``
    (13 entries; its foam and ``m`` are dropped)."""
    parts = [np.asarray(v, float), [t], np.ravel(ranges)]
    for x in xs:
        x = np.asarray(x, float)
        parts.append(np.concatenate([x[:2], x[4:]]))
    return np.concatenate(parts)


def unpack_x(y, lay: Layout, i: int) -> np.ndarray:
    """The single-range ``x`` (13 entries) of range ``i`` in ``y``."""
    y = np.asarray(y, float)
    j = lay.x_index(i)
    return np.concatenate([y[j:j + 2], [y[6], y[N_V]], y[j + 2:j + N_X]])
