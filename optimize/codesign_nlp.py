"""The co-design NLP: the rows of :mod:`~cagegrasp.optimize.nlp` for K object ranges, with the
design vector as variables (CasADi + IPOPT, built once per hand structure and K).

Variables ``y`` (mm; angles in rad)::

    V (7: rho0, l0, l1, l2, thickness, width, foam), t, R (2K: R_min_k, R_max_k),
    then per range k: q1_k, q2_k and the auxiliaries of the single-range NLP (all but q, foam, m)

Each range's rows are the single-range NLP's rows
(:func:`cagegrasp.optimize.nlp.nlp_problem`, a CasADi Function of ``x`` and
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
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from cagegrasp.design.bounds import VECTOR_KEYS, base_vector, design_at
from cagegrasp.design.hand import HandDesign
from cagegrasp.exceptions import SolverError
from cagegrasp.kinematics.parametric import design_vector, layout, template_key
from cagegrasp.optimize.nlp import INF, IPOPT_OPTS, P_LAYOUT, X_INDEX, X_NAMES, build_nlp, mode_bounds, nlp_problem
from cagegrasp.optimize.pieces import Mode
from cagegrasp.tolerances import AFFINE_REL, ROW_VIOL
from cagegrasp.units import M_TO_MM

if TYPE_CHECKING:
    from collections.abc import Sequence

N_V = len(VECTOR_KEYS)
V_INDEX = {key: i for i, key in enumerate(VECTOR_KEYS)}   #: the named layout of ``V``
#: The single-range variables each range has of its own: all but the shared ``foam`` (a
#: design key) and ``m`` (the common ``t``), in the single-range order.
PER_RANGE = tuple(name for name in X_NAMES if name not in ("foam", "m"))
N_X = len(PER_RANGE)       #: per-range variables
X_OF_RANGE = np.array([X_INDEX[name] for name in PER_RANGE])   #: their indices in the single-range x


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
    if not err <= AFFINE_REL * max(1.0, float(np.abs(d0).max())):
        raise SolverError(f"the design vector is not affine in the design keys ({err:.3g})")
    return A, b


@dataclass(frozen=True)
class Layout:
    """Where things are in ``y`` and ``g`` of the K-range NLP (module docstring):
    ``y = (V, t, R, x_0 .. x_{K-1})``, ``x_k`` the :data:`PER_RANGE` variables of range
    ``k``; ``g`` = K blocks of single-range rows, then per range the soft half-length
    rows, then the design rows (:func:`_design_rows`), the cover and the order rows."""

    k: int
    n_y: int
    n_g1: int               # rows of one range's block (single-range rows)
    soft_s: tuple           # row index of softpt_s{j} within a block

    @property
    def t_index(self) -> int:
        return N_V

    def x_index(self, k: int) -> int:
        return N_V + 1 + 2 * self.k + N_X * k

    def r_index(self, k: int) -> int:
        return N_V + 1 + 2 * k


def _single_range_x(xk, foam, t) -> ca.SX:
    """The single-range ``x`` of one range: its :data:`PER_RANGE` variables ``xk`` with the
    shared ``foam`` and the common margin ``t`` in the places :data:`X_NAMES` gives them."""
    shared = {"foam": foam, "m": t}
    return ca.vertcat(*[shared[name] if name in shared else xk[PER_RANGE.index(name)]
                        for name in X_NAMES])


def _single_range_p(r_min, r_max, max_strain, d) -> ca.SX:
    """The single-range solver's parameters ``[p; d]``: every margin in the epigraph
    (weights 1, floors 0), no cut slot switched on."""
    p = ca.SX.zeros(P_LAYOUT.size)
    p[P_LAYOUT.r_min], p[P_LAYOUT.r_max], p[P_LAYOUT.max_strain] = r_min, r_max, max_strain
    for i in range(P_LAYOUT.weights.start, P_LAYOUT.weights.stop):
        p[i] = 1.0
    return ca.vertcat(p, d)


def _design_rows(V) -> ca.SX:
    """The manufacturing constraints of :data:`~cagegrasp.design.bounds.CONSTRAINTS` that
    are rows (each ``>= 0``; ``finger_base_radius <= palm_plate_radius`` is a bound)."""
    rho0, l0, th = (V[V_INDEX[key]] for key in ("finger_base_radius", "link_lengths[0]", "link_thickness"))
    return ca.vertcat(rho0 - th, l0 - 0.5 * th)


@functools.lru_cache(maxsize=8)
def _codesign_problem(st, rep: HandDesign, base: HandDesign, k: int):
    """``(nlp dict, layout)`` of K ranges (built once per structure, base and K)."""
    nlp1, rows = nlp_problem(st, rep)
    G = ca.Function("g1", [nlp1["x"], nlp1["p"]], [nlp1["g"]])
    A, b = design_map(base)
    names = [name for name, _, _ in rows]
    soft_s = tuple(names.index(f"softpt_s{j}") for j in range(3))
    dlay = layout(st)
    V = ca.SX.sym("V", N_V)
    t = ca.SX.sym("t")
    R = ca.SX.sym("R", 2 * k)
    xs = [ca.SX.sym(f"x{i}", N_X) for i in range(k)]
    ms = ca.SX.sym("ms")
    d = ca.mtimes(ca.DM(A), V) + ca.DM(b)
    hs = [M_TO_MM * d[dlay.ref(f"soft{j}").half_along] for j in range(3)]   # mm
    g = [G(_single_range_x(xs[i], V[V_INDEX["foam"]], t), _single_range_p(R[2 * i], R[2 * i + 1], ms, d))
         for i in range(k)]
    for i in range(k):
        for j in range(3):
            s = g[i][soft_s[j]]
            g.append(ca.vertcat(hs[j] - s, hs[j] + s))
    g.append(_design_rows(V))
    for i in range(k - 1):
        g.append(R[2 * i + 1] - R[2 * i + 2])
    for i in range(k):
        g.append(R[2 * i + 1] - R[2 * i])
    y = ca.vertcat(V, t, R, *xs)
    nlp = {"x": y, "p": ms, "f": -t, "g": ca.vertcat(*g)}
    return nlp, Layout(k, int(y.numel()), len(rows), soft_s)


@functools.lru_cache(maxsize=8)
def _codesign_solver(st, rep: HandDesign, base: HandDesign, k: int, max_iter: int):
    nlp, lay = _codesign_problem(st, rep, base, k)
    opts = dict(IPOPT_OPTS, **{"ipopt.max_iter": max_iter})
    return ca.nlpsol("cagegrasp_codesign", "ipopt", nlp, opts), lay


def codesign_rows(base: HandDesign, k: int) -> tuple[ca.Function, Layout]:
    """``(g, layout)``: the K-range NLP's rows as a Function of ``(y, max_strain)``."""
    nlp, lay = _codesign_problem(*template_key(base), base, k)
    return ca.Function("codesign_g", [nlp["x"], nlp["p"]], [nlp["g"]]), lay


def codesign_solver(base: HandDesign, k: int, max_iter: int = 300) -> tuple[ca.Function, Layout]:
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


def solve_joint(base: HandDesign, modes: tuple[Mode, ...], y0: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                r_lo: Sequence[float] | np.ndarray, r_hi: Sequence[float] | np.ndarray, cover: bool,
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
        lbx[j:j + N_X], ubx[j:j + N_X] = lbx1[X_OF_RANGE], ubx1[X_OF_RANGE]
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
        ok = viol <= ROW_VIOL
        status = status if ok else f"{status} (constraint violation {viol:.2e})"
    ranges = tuple((float(y[lay.r_index(i)]), float(y[lay.r_index(i) + 1])) for i in range(k))
    poses = tuple((float(np.degrees(y[lay.x_index(i)])), float(np.degrees(y[lay.x_index(i) + 1])))
                  for i in range(k))
    return JointSolution(tuple(float(v) for v in y[:N_V]), float(y[lay.t_index]), ranges, poses,
                         tuple(y.tolist()), ok, status, int(st.get("iter_count", 0)))


def pack_start(v: Sequence[float] | np.ndarray, t: float, ranges: Sequence[tuple[float, float]],
               xs: Sequence[np.ndarray]) -> np.ndarray:
    """``y0`` from a design vector, ``t``, the ranges and per range the single-range ``x``
    (its foam and ``m`` are dropped: :data:`PER_RANGE`)."""
    parts = [np.asarray(v, float), [t], np.ravel(ranges)]
    for x in xs:
        parts.append(np.asarray(x, float)[X_OF_RANGE])
    return np.concatenate(parts)
