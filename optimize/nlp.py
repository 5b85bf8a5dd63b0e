"""The smooth NLP of docs/geometry.md section 5, built once per hand structure (CasADi + IPOPT).

Variables ``x`` (radians inside; mm otherwise)::

    q1, q2, foam, m, u, eta, rho_s, z, phi0, phi1, phi2, psi1, psi2

Parameters ``p``: ``R_min, R_max, max_strain``, then per margin ``k`` in
``tip, side, soft, fit`` a weight ``w_k`` and a floor ``fl_k``; the margin ``k``
is constrained to be at least ``t_k = w_k m + (1 - w_k) fl_k`` (``w = 1``: the
epigraph of section 5; ``w = 0``: fixed at a floor, for the lexicographic
tie-break). The objective is ``max m``. The solver's own parameter vector is
``[p; d]``, ``d`` the design vector of :mod:`cagegrasp.kinematics.parametric`
(:meth:`NLP.full_p`): one solver serves every design of a hand structure.

Every max/min of section 3 reaches IPOPT as smooth constraints. The discrete
structure is a :class:`~cagegrasp.optimize.pieces.Mode` (region signs, peak
point, soft part), chosen through the bounds only: a row a mode does not use gets
both bounds infinite, and a solve drops those rows (:func:`row_solver`, one IPOPT
solver per row set, built from the same expressions):

* ``tip = R_min - r_tip``, ``r_tip`` the region's tip corner (``T2top`` if
  ``beta2 > 0``, else ``T2bot``): one smooth row.
* ``side``: ``L = sqrt(3) u - w/2`` with the auxiliary ``u``: ``r(P*) - u = 0``
  and ``r(P) - u <= -delta`` for the region's other points (so ``P*`` is the strict
  maximum and ``L`` is exact; ``delta`` = :data:`STRICT` mm keeps ``h_star`` from
  jumping to another point, the only place a candidate change could make the
  reference disagree). Then ``2 (R_min - t_side) >= L``.
* ``soft``: peak ``B``: the room is ``rho0 - r_soft``: one linear row. Otherwise
  ``eta = z(P*)`` and ``(rho_s, eta)`` must lie in the chosen soft rectangle
  (two two-sided rows in its own frame), with ``rho_s <= R_min - t_soft``;
  ``room = min_k r_lo_k <= rho_s``, so the row is exact when the chosen part
  is the innermost (a disjunction resolved by the mode) and conservative otherwise.
* ``fit``: the sphere's height ``z`` is a variable (``0 <= z <= h_open``, palm
  ``z >= R``); for each effective rectangle ``dist((0, z), E) >= R`` is written
  with a separating direction ``v = (cos phi, sin phi)``: ``v . ((0, z) - c_i) >= R``
  for its 4 corners, which holds for some ``phi`` iff the signed distance is at
  least ``R`` (the support function of a convex polygon is attained at a
  vertex); knuckles likewise with ``psi`` and the centre. ``R = R_max + t_fit``.
* collisions: every rigid corner and the knuckles at ``r >= w / (2 sqrt 3)``
  (smallest gap >= 0, which implies ``r_tip > 0``) and at ``z >= 0`` (palm);
  the domain ``|q1| <= 80``, ``|q1 + q2| <= 80`` deg.

Derivatives are CasADi's exact ones of the symbolic Pinocchio kinematics
(:func:`~cagegrasp.kinematics.parametric.parametric_parts`, the design's
lengths as parameters, so one solver serves every design of a hand structure).
"""

from __future__ import annotations

import functools
import math
import threading
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from cagegrasp.design.conditions import MARGIN_NAMES
from cagegrasp.design.hand import HandDesign
from cagegrasp.kinematics.backend import CA
from cagegrasp.kinematics.geometry import Disc, Rect
from cagegrasp.kinematics.hand_model import hand_model
from cagegrasp.kinematics.parametric import design_vector, parametric_parts, template_key
from cagegrasp.kinematics.pose_checks import DOMAIN_BETA_DEG
from cagegrasp.kinematics.soft_sound import BODIES_3D, MAX_CROSSINGS, axis_distances, body_distances_3d
from cagegrasp.optimize.nlp_store import stored_problem
from cagegrasp.optimize.pieces import PEAK_POINTS, Mode, points
from cagegrasp.tolerances import BETA_EPS, STRICT
from cagegrasp.units import DEG, M_TO_MM, deg_to_rad

if TYPE_CHECKING:
    from collections.abc import Sequence

    from cagegrasp.kinematics.parametric import Structure
    from cagegrasp.kinematics.soft_sound import Cut

SQRT3 = math.sqrt(3.0)
DOMAIN = deg_to_rad(DOMAIN_BETA_DEG)  #: rad
INF = math.inf
K_CHAIN = MAX_CROSSINGS  #: height variables of the sound soft row's chain
X_NAMES = ("q1", "q2", "foam", "m", "u", "eta", "rho_s", "z",
           "phi0", "phi1", "phi2", "psi1", "psi2") + tuple(f"zc{i}" for i in range(1, K_CHAIN + 1))
X_INDEX = {name: i for i, name in enumerate(X_NAMES)}   #: the named layout of ``x``
I_ZC = X_INDEX["zc1"]    #: index of zc1 in x
N_CUTS = 3               #: cut slots (exact-check witnesses) of the sound soft row
CUT_WIDTH = 4 + len(BODIES_3D)   #: per slot: point (3, mm), on/off flag, one-hot body
N_P0 = 3 + 2 * len(MARGIN_NAMES)
N_P = N_P0 + N_CUTS * CUT_WIDTH


@dataclass(frozen=True)
class ParamLayout:
    """The named layout of the parameter vector ``p`` (module docstring; before the design
    vector ``d`` that the solver's own parameters append): the one source of every index
    into it."""

    r_min: int
    r_max: int
    max_strain: int
    weights: slice          #: ``w_k`` per margin of MARGIN_NAMES
    floors: slice           #: ``fl_k`` per margin
    cuts: slice             #: N_CUTS slots of CUT_WIDTH
    size: int

    def weight(self, margin: str) -> int:
        return self.weights.start + MARGIN_NAMES.index(margin)

    def floor(self, margin: str) -> int:
        return self.floors.start + MARGIN_NAMES.index(margin)

    def cut(self, j: int) -> slice:
        """Cut slot ``j``: point (3, mm), on/off flag, one-hot body (:data:`BODIES_3D`)."""
        start = self.cuts.start + j * CUT_WIDTH
        return slice(start, start + CUT_WIDTH)


P_LAYOUT = ParamLayout(0, 1, 2, slice(3, 3 + len(MARGIN_NAMES)), slice(3 + len(MARGIN_NAMES), N_P0),
                       slice(N_P0, N_P), N_P)


@dataclass
class NLP:
    """One design's NLP: the tie-break's functions and the row bookkeeping for the modes
    (a solve uses :func:`row_solver`).

    The functions, the rows and the lock are shared by every design of one hand
    structure (:mod:`cagegrasp.kinematics.parametric`); a design is its vector
    ``dvec``, appended to the parameters by :meth:`full_p`.
    """

    design: HandDesign
    hess_l: ca.Function    # (x, p, lam_f, lam_g) -> the Lagrangian's Hessian over x, upper triangle
    rows: dict             # name -> (index, default lower, default upper)
    n_g: int
    family: dict           # margin name -> list of (row index, |d row / d t_k|)
    lock: threading.Lock
    jac_g: ca.Function     # (x, p) -> (g, dg/dx) (for the pinned test)
    dvec: np.ndarray = None   # the design vector (parametric.design_vector)
    max_iter: int = 150       # the solver's iteration limit
    kind: str = "cold"        # the solver's options: "cold", "warm" or "lex" (:func:`_solver`)

    def full_p(self, p: Sequence[float] | np.ndarray) -> np.ndarray:
        """The solver's parameter vector: :func:`params` followed by the design vector."""
        return np.concatenate([np.asarray(p, float), self.dvec])


def _rows(design, x, p, parts0):
    """The constraint rows as ``(name, expr, lb, ub)``; mode rows get neutral bounds.

    ``parts0``: the symbolic parts, expressions of ``x[0], x[1]`` and the design
    vector; ``design``: the design scalars as symbols (see :func:`nlp_problem`).
    """
    q1, q2, foam, m, u, eta, rho_s, z = (x[X_INDEX[n]] for n in X_NAMES[:8])
    phis, psis = [x[X_INDEX[f"phi{i}"]] for i in range(3)], [x[X_INDEX[f"psi{i}"]] for i in (1, 2)]
    r_min, r_max, ms = p[P_LAYOUT.r_min], p[P_LAYOUT.r_max], p[P_LAYOUT.max_strain]
    t = {k: p[P_LAYOUT.weight(k)] * m + (1 - p[P_LAYOUT.weight(k)]) * p[P_LAYOUT.floor(k)]
         for k in MARGIN_NAMES}
    ht, hw = design.half_thickness, 0.5 * design.link_width
    pts = {k: (ca.SX(r), ca.SX(zz)) for k, (r, zz) in points(parts0, design).items()}
    rect = lambda rc: {f: ca.SX(getattr(rc, f)) for f in ("cr", "cz", "ar", "az", "nr", "nz", "hs")}  # noqa: E731
    rigid = [rect(rc) for rc in parts0.rigid]
    soft_axes = [rect(rc) for rc in parts0.soft_axes]
    kn = [(ca.SX(dc.cr), ca.SX(dc.cz)) for dc in parts0.knuckles]
    rows = []
    add = lambda name, e, lb, ub: rows.append((name, e, lb, ub))  # noqa: E731
    # tip (22)
    add("tip_top", r_min - pts["T2top"][0] - t["tip"], 0.0, INF)
    add("tip_bot", r_min - pts["T2bot"][0] - t["tip"], 0.0, INF)
    # side (23): u = r(P*), other points strictly below
    for name in ("B",) + PEAK_POINTS:
        add(f"u_{name}", pts[name][0] - u, -INF, INF)
    for name in PEAK_POINTS:
        add(f"eta_{name}", pts[name][1] - eta, -INF, INF)
    add("side", 2.0 * (r_min - t["side"]) - (SQRT3 * u - hw), 0.0, INF)
    # soft (24)
    add("soft_A", r_min - t["soft"] - (design.finger_base_radius - ht - foam), -INF, INF)
    for k, rc in enumerate(soft_axes):
        dr, dz = rho_s - rc["cr"], eta - rc["cz"]
        add(f"softpt_s{k}", dr * rc["ar"] + dz * rc["az"], -INF, INF)
        tt = dr * rc["nr"] + dz * rc["nz"]
        add(f"softpt_lo{k}", tt + ht + foam, -INF, INF)
        add(f"softpt_hi{k}", ht + foam - tt, -INF, INF)
    add("soft_B", r_min - t["soft"] - rho_s, -INF, INF)
    # fit (12)-(13)
    R = r_max + t["fit"]
    add("fit_hopen_top", pts["T2top"][1] - z, -INF, INF)
    add("fit_hopen_bot", pts["T2bot"][1] - z, -INF, INF)
    add("fit_palm", z - R, 0.0, INF)
    r_eff = ht + (1.0 - ms) * foam
    for k, rc in enumerate(soft_axes):
        vr, vz = ca.cos(phis[k]), ca.sin(phis[k])
        for ss, tt in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            cr = rc["cr"] + ss * rc["hs"] * rc["ar"] + tt * r_eff * rc["nr"]
            cz = rc["cz"] + ss * rc["hs"] * rc["az"] + tt * r_eff * rc["nz"]
            add(f"fit_E{k}", vr * (0.0 - cr) + vz * (z - cz) - R, 0.0, INF)
    for j, (cr, cz) in enumerate(kn):
        add(f"fit_K{j}", ca.cos(psis[j]) * (0.0 - cr) + ca.sin(psis[j]) * (z - cz) - ht - R, 0.0, INF)
    # soft_sound: the on-axis chain certificate and the cuts (kinematics.soft_sound)
    X = r_min - t["soft"]
    soft_rects = [Rect(rc["cr"], rc["cz"], rc["ar"], rc["az"], rc["nr"], rc["nz"], rc["hs"], ht + foam)
                  for rc in soft_axes]
    discs = [Disc(cr, cz, ht) for cr, cz in kn]
    zcs = [x[I_ZC + i] for i in range(K_CHAIN)]
    for b, dist in enumerate(axis_distances(0.0 * foam, soft_rects, discs, CA)):
        add(f"ss_start_{b}", dist - X, -INF, INF)
    for i, zc in enumerate(zcs, start=1):
        for b, dist in enumerate(axis_distances(zc, soft_rects, discs, CA)):
            add(f"ss_c{i}_{b}", dist - X, -INF, INF)
        if i > 1:
            add(f"ss_ord{i}", zc - zcs[i - 2], -INF, INF)
    for tip in ("top", "bot"):
        h_open = pts["T2top" if tip == "top" else "T2bot"][1]
        for b, dist in enumerate(axis_distances(h_open, soft_rects, discs, CA)):
            add(f"ss_{tip}_{b}", dist - X, -INF, INF)
    rigid_rects = [Rect(rc["cr"], rc["cz"], rc["ar"], rc["az"], rc["nr"], rc["nz"], rc["hs"], ht)
                   for rc in rigid]
    for j in range(N_CUTS):
        c = p[P_LAYOUT.cut(j)]
        ds = body_distances_3d(c[0], c[1], c[2], rigid_rects, soft_rects, discs, hw, CA)
        add(f"ss_cut{j}", sum(c[4 + b] * ds[b] for b in range(len(BODIES_3D))) - X, -INF, INF)
    # collisions and domain
    rmin_ok = hw / SQRT3
    for k in (1, 2):
        rc = rigid[k]
        for ss, tt in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            cr = rc["cr"] + ss * rc["hs"] * rc["ar"] + tt * ht * rc["nr"]
            cz = rc["cz"] + ss * rc["hs"] * rc["az"] + tt * ht * rc["nz"]
            add(f"col_r{k}", cr - rmin_ok, 0.0, INF)
            # palm (docs/geometry.md section 10): the soft part's corners, which contain the cuboid's
            add(f"col_z{k}", rc["cz"] + ss * rc["hs"] * rc["az"] + tt * (ht + foam) * rc["nz"], 0.0, INF)
    add("col_rK", kn[1][0] - ht - rmin_ok, 0.0, INF)
    add("col_zK", kn[1][1] - ht, 0.0, INF)
    add("beta2", q1 + q2, -DOMAIN, DOMAIN)
    return rows


#: IPOPT options. ``mu_init`` 1e-2 (default 0.1): the starts are grid cells already
#: close to a local optimum; over 42 ranges (the benchmark's and 36 random ones on three
#: designs) it took 8% fewer iterations than the default, every optimum unchanged
#: (to 1e-6 mm); the adaptive barrier strategies took 30-75% more and lost optima.
IPOPT_OPTS = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
              "ipopt.tol": 1e-9, "ipopt.constr_viol_tol": 1e-9,  # tol-ok: IPOPT options, documented above
              "ipopt.acceptable_iter": 0,
              "ipopt.bound_relax_factor": 0.0, "ipopt.mu_init": 1e-2,  # tol-ok: IPOPT option, documented above
              "error_on_fail": False}


@functools.lru_cache(maxsize=8)
def nlp_problem(st: Structure, design: HandDesign) -> tuple[dict, tuple[tuple[str, float, float], ...]]:
    """``(nlp dict, rows)`` of a hand structure, built once (shared by :func:`build_nlp`,
    :func:`build_warm_nlp` and :func:`build_lex_nlp`, and by every design of the structure).

    The parametric kinematics' own symbols ``q = (q1, q2)`` of
    :func:`~cagegrasp.kinematics.parametric.parametric_parts` are the first two
    entries of ``x`` (``x = [q; aux]``, still purely symbolic as nlpsol requires),
    and its design vector ``d`` the last entries of the parameters (``[p; d]``),
    so the parts' expressions enter the rows as they are. Kept on disk between
    processes (:mod:`cagegrasp.optimize.nlp_store`): a new process decodes them
    instead of building them again.
    """
    def build():
        q, dsym, parts0, scalars = parametric_parts(design)
        x = ca.vertcat(q, ca.SX.sym("aux", len(X_NAMES) - 2))
        p = ca.SX.sym("p", N_P)
        rows = _rows(scalars, x, p, parts0)
        g = ca.vertcat(*[e for _, e, _, _ in rows])
        return ({"x": x, "p": ca.vertcat(p, dsym), "f": -x[3], "g": g},
                tuple((name, lb, ub) for name, _, lb, ub in rows))

    return stored_problem(st, build)


@functools.lru_cache(maxsize=16)
def _solver(st, design: HandDesign, max_iter: int, kind: str = "cold"):
    """``(hess_l, jac_g, rows index, n_g, family, lock)`` of a structure (built once).

    ``jac_g`` ``(x, p) -> (g, dg/dx)`` and ``hess_l`` ``(x, p, lam_f, lam_g) -> the upper
    triangle of d2(lam_f f + lam_g' g)/dx2`` serve the tie-break's tests
    (:mod:`~cagegrasp.optimize.local`). They are the functions IPOPT is given, made by
    CasADi's ``Function.factory`` from the NLP's expressions as ``nlpsol`` makes them
    (``jac:g:x``, ``triu:hess:gamma:x:x``; the same values bit for bit), without building
    a solver of the whole NLP: that took 53 ms of a process's first call, these 36 ms.
    A solve uses :func:`row_solver` with the kind's options: ``"cold"`` (with
    :data:`COLD_OPTS`), ``"warm"`` (with :data:`WARM_OPTS`) or ``"lex"`` (with
    :data:`LEX_OPTS`). One lock per kind (its row solvers).
    """
    if kind != "cold":
        return (*_solver(st, design, max_iter, "cold")[:5], threading.Lock())
    nlp, rows = nlp_problem(st, design)
    oracle = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]], ["x", "p"], ["f", "g"])
    jac_g = oracle.factory("nlp_jac_g", ["x", "p"], ["g", "jac:g:x"])
    hess_l = oracle.factory("nlp_hess_l", ["x", "p", "lam:f", "lam:g"], ["triu:hess:gamma:x:x"],
                            {"gamma": ["f", "g"]})
    index: dict = {}
    for i, (name, lb, ub) in enumerate(rows):
        index.setdefault(name, []).append((i, lb, ub))
    fam = {"tip": [(index[n][0][0], 1.0) for n in ("tip_top", "tip_bot")],
           "side": [(index["side"][0][0], 2.0)],
           "soft": [(index[n][0][0], 1.0) for n in ("soft_A", "soft_B")]
                   + [(entries[0][0], 1.0) for n, entries in index.items() if n.startswith("ss_")
                      and not n.startswith("ss_ord")],
           "fit": [(i, 1.0) for n in ("fit_palm", "fit_E0", "fit_E1", "fit_E2", "fit_K0", "fit_K1")
                   for i, _, _ in index[n]]}
    return hess_l, jac_g, index, len(rows), fam, threading.Lock()


@functools.lru_cache(maxsize=32)
def build_nlp(design: HandDesign, max_iter: int = 150) -> NLP:
    """A design's NLP with the cold solves' options (built once per hand structure and
    iteration limit; its IPOPT solvers, per row set, by :func:`row_solver`)."""
    hess_l, jac_g, index, n_g, fam, lock = _solver(*template_key(design), max_iter, "cold")
    return NLP(design, hess_l, index, n_g, fam, lock, jac_g, design_vector(design), max_iter, "cold")


#: IPOPT warm-start options for continuation (a start that is a neighbouring optimum
#: with its multipliers): few iterations instead of a fresh interior-point path.
WARM_OPTS = {"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-6,  # tol-ok: IPOPT options
             "ipopt.warm_start_mult_bound_push": 1e-6, "ipopt.mu_init": 1e-6}  # tol-ok: IPOPT options


@functools.lru_cache(maxsize=32)
def build_warm_nlp(design: HandDesign, max_iter: int = 150) -> NLP:
    """The same NLP as :func:`build_nlp` with IPOPT's warm-start options (:data:`WARM_OPTS`).

    Used by the pose table of :mod:`~cagegrasp.optimize.select` to continue an
    optimum from one object size to the next (``x0``, ``lam_x0`` and ``lam_g0``
    from the neighbour).
    """
    hess_l, jac_g, index, n_g, fam, lock = _solver(*template_key(design), max_iter, "warm")
    return NLP(design, hess_l, index, n_g, fam, lock, jac_g, design_vector(design), max_iter, "warm")


#: IPOPT options of the tie-break's later stages (:func:`build_lex_nlp`). A later stage
#: starts at the previous stage's optimum and maximises ``m`` over the margins still free
#: while the fixed ones keep their floors (``LEX_SLACK`` below the values reached): the
#: rows of the fixed margins stay active along the way, and their multipliers are
#: degenerate (several rows hold the same margin). With the stage-1 options IPOPT's
#: multipliers blew up there (dual infeasibility ~1e6 while the point no longer moved)
#: and 6 of the 19 later stages of 35 requests (the benchmark's and 29 others on both
#: bundled designs) hit the 150-iteration limit, ending the tie-break early;
#: ``recalc_y`` (the equality multipliers re-estimated by least squares whenever the
#: rows are feasible, IPOPT's remedy for such degeneracy) with the adaptive barrier
#: update converged in all 19, 312 iterations in all against 1267, each to the same
#: optimum as the stages that converged before (5 decimals).
LEX_OPTS = {"ipopt.mu_strategy": "adaptive", "ipopt.recalc_y": "yes"}
#: IPOPT options of the cold solves (:func:`build_nlp`'s row solvers: the starts of
#: ``max m`` at grid cells and the capped search's first stage), on top of
#: :data:`IPOPT_OPTS`; the termination tests are unchanged (``tol``, ``constr_viol_tol``
#: 1e-9, no acceptable level). A start's multipliers are unknown: IPOPT's least-squares
#: estimate (``constr_mult_init_max`` 1000) made the first Lagrangian Hessians indefinite
#: there, and the inertia correction's regularisation (``delta_w`` up to 1e2 at the first
#: iteration, then divided by 3 per iteration: ``perturb_dec_fact`` 1/3) kept about ten
#: iterations to steps of ~1e-2. With zero initial multipliers (``constr_mult_init_max``
#: 0) and the regularisation let down 100-fold per iteration (``perturb_dec_fact`` 0.01):
#: the 101 requests of both bundled designs (both conditions, fixed foams and foam
#: bounds) took 8900 iterations in all instead of 11906, the benchmark's six 333
#: instead of 469 (compact_gripper 20: 138 -> 96, 22-26: 145 -> 83). Every answer kept
#: its design margin (largest change 5.5e-11 mm), every sorted margin within 1.2e-9 mm
#: (IPOPT's tolerance), feasibility, the exact check's verdict and the cuts. The
#: tie-break's stages keep :data:`LEX_OPTS` (these options there were slower overall).
#: A few starts went far downhill with these options (to stationary points 30 to 97 mm
#: below the start): such a solve is solved again with :data:`IPOPT_OPTS` alone
#: (:func:`~cagegrasp.optimize.local.solve_mode`).
COLD_OPTS = {"ipopt.constr_mult_init_max": 0.0,
             "ipopt.perturb_dec_fact": 0.01}  # tol-ok: IPOPT options, documented above
_KIND_OPTS = {"cold": COLD_OPTS, "plain": {}, "warm": WARM_OPTS, "lex": LEX_OPTS}


@functools.lru_cache(maxsize=32)
def build_lex_nlp(design: HandDesign, max_iter: int = 150) -> NLP:
    """The same NLP as :func:`build_nlp` with the tie-break stages' options (:data:`LEX_OPTS`);
    built at the first tie-break stage of a hand structure."""
    hess_l, jac_g, index, n_g, fam, lock = _solver(*template_key(design), max_iter, "lex")
    return NLP(design, hess_l, index, n_g, fam, lock, jac_g, design_vector(design), max_iter, "lex")


def solve_rows(lbg: np.ndarray, ubg: np.ndarray) -> np.ndarray:
    """The rows a solve keeps (indices into ``g``): those with a finite bound (:func:`row_solver`)."""
    return np.flatnonzero(np.isfinite(lbg) | np.isfinite(ubg))


def row_solver(nlp: NLP, keep: tuple[int, ...], kind: str | None = None) -> ca.Function:
    """The IPOPT solver of ``nlp``'s NLP restricted to the rows ``keep`` (:func:`solve_rows`),
    with the options of ``kind`` (default ``nlp.kind``; ``"plain"``: :data:`IPOPT_OPTS`
    alone, a cold solve's second try, :func:`~cagegrasp.optimize.local.solve_mode`); built
    once per hand structure, kind and row set.

    A mode enforces about a third of the rows (:func:`mode_bounds`: 45 to 50 of 137);
    the others have both bounds infinite and constrain nothing. IPOPT would still carry
    each as an inequality with an unbounded slack, a row and a column more in every KKT
    system it factorises: with them an iteration costs about twice as much (0.66
    against 0.31 ms, the 118 solves of 35 requests on both bundled designs replayed).
    Without them IPOPT takes another path (the free rows' residuals ``g_i(x) - s_i``
    no longer enter its constraint violation) and needs more iterations on the flat
    optima (3592 against 2772 over those solves; 3477 against 2732 over the requests
    themselves), 39% less time in all. Every answer of the 35 requests is the same
    (design margin within 3e-10 mm, every sorted margin within 2.3e-9 mm, feasibility
    and the exact check's verdict unchanged). A free row's multiplier is zero
    (:func:`~cagegrasp.optimize.local.solve_mode` returns the full ``lam_g``).

    The solver is generated from the structure's expressions (:func:`nlp_problem`), its
    derivatives for these rows only: about 10 ms, once per row set and process. The
    builds are serialised (:data:`_BUILD_LOCK`: CasADi's symbolic expressions are shared
    by the structure's solvers and not safe to build from in two threads at once).
    """
    with _BUILD_LOCK:
        return _row_solver(*template_key(nlp.design), nlp.max_iter, kind or nlp.kind, keep)


_BUILD_LOCK = threading.Lock()


@functools.lru_cache(maxsize=256)
def _row_solver(st, design: HandDesign, max_iter: int, kind: str, keep: tuple[int, ...]) -> ca.Function:
    prob, _ = nlp_problem(st, design)
    opts = dict(IPOPT_OPTS, **_KIND_OPTS[kind], **{"ipopt.max_iter": max_iter})
    return ca.nlpsol(f"cagegrasp_ipopt_{kind}_rows", "ipopt", dict(prob, g=prob["g"][list(keep)]), opts)


def mode_bounds(nlp: NLP, mode: Mode, foam: tuple[float, float], p: np.ndarray | None = None,
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(lbx, ubx, lbg, ubg)`` for a mode and foam bounds (mm).

    A mode with a ``chain`` is the sound soft condition: the chain's rows are
    enforced and the paper's soft rows (24) left free; without one, the paper's.
    ``p``: the parameters (:func:`params`), whose cut slots switch their rows on.
    """
    d = nlp.design
    s1, s2, s3 = mode.signs
    q1lo, q1hi = (max(d.q1_limits[0], -DOMAIN_BETA_DEG) * DEG, min(d.q1_limits[1], DOMAIN_BETA_DEG) * DEG)
    q2lo, q2hi = d.q2_limits[0] * DEG, d.q2_limits[1] * DEG
    q1lo, q1hi = (max(q1lo, 0.0), q1hi) if s1 == "+" else (q1lo, min(q1hi, 0.0))
    q2lo, q2hi = (max(q2lo, 0.0), q2hi) if s2 == "+" else (q2lo, min(q2hi, 0.0))
    big = 1e4
    sound = mode.chain is not None
    lbx = [q1lo, q2lo, foam[0], -big, -big, -big, -big, 0.0, -1.0, -1.0, -1.0, -1.0, -1.0]
    ubx = [q1hi, q2hi, foam[1], big, big, big, big, big, 7.3, 7.3, 7.3, 7.3, 7.3]
    lbx += [0.0] * K_CHAIN
    ubx += [0.0] * K_CHAIN   # unused heights are fixed (a free unused variable: see below)
    if mode.peak == "B" or sound:  # eta and rho_s enter no row of this mode: fixed, not left free
        lbx[5] = ubx[5] = lbx[6] = ubx[6] = 0.0  # (a free, unused variable makes the KKT
        #                                          matrix singular: huge steps, no convergence)
    lbg, ubg = np.empty(nlp.n_g), np.empty(nlp.n_g)
    for entries in nlp.rows.values():
        for i, lb, ub in entries:
            lbg[i], ubg[i] = lb, ub

    def setb(name, lb, ub):
        for i, _, _ in nlp.rows[name]:
            lbg[i], ubg[i] = lb, ub

    top = s3 == "+"
    setb("tip_top" if top else "tip_bot", 0.0, INF)
    setb("tip_bot" if top else "tip_top", -INF, INF)
    setb("fit_hopen_top" if top else "fit_hopen_bot", 0.0, INF)
    setb("beta2", BETA_EPS if top else -DOMAIN, DOMAIN if top else 0.0)
    for name in mode.region.side:
        setb(f"u_{name}", 0.0, 0.0) if name == mode.peak else setb(f"u_{name}", -INF, -STRICT)
    if sound:
        chain = mode.chain
        setb(f"ss_start_{chain[0]}", -INF, 0.0)
        for i in range(1, len(chain)):
            lbx[I_ZC + i - 1], ubx[I_ZC + i - 1] = 0.0, big
            setb(f"ss_c{i}_{chain[i - 1]}", -INF, 0.0)
            setb(f"ss_c{i}_{chain[i]}", -INF, 0.0)
            if i > 1:
                setb(f"ss_ord{i}", 0.0, INF)
        setb(f"ss_{'top' if top else 'bot'}_{chain[-1]}", -INF, 0.0)
    elif mode.peak == "B":
        setb("soft_A", 0.0, INF)
    else:
        setb(f"eta_{mode.peak}", 0.0, 0.0)
        k = mode.soft
        hs = soft_half_lengths(d)[k]
        setb(f"softpt_s{k}", -hs, hs)
        setb(f"softpt_lo{k}", 0.0, INF)
        setb(f"softpt_hi{k}", 0.0, INF)
        setb("soft_B", 0.0, INF)
    if p is not None:
        for j in range(N_CUTS):
            if p[P_LAYOUT.cut(j).start + 3] > 0.5:
                setb(f"ss_cut{j}", -INF, 0.0)
    return np.array(lbx), np.array(ubx), lbg, ubg


@functools.lru_cache(maxsize=32)
def soft_half_lengths(design: HandDesign) -> tuple[float, float, float]:
    """Half lengths of the soft cylinders along their axes (mm), from the model."""
    refs = {ref.role: ref for ref in hand_model(design).refs}
    return tuple(M_TO_MM * refs[f"soft{k}"].half_along for k in range(3))


def params(r_min: float, r_max: float, max_strain: float, weights: Sequence[float] = (1, 1, 1, 1),
           floors: Sequence[float] = (0, 0, 0, 0), cuts: Sequence[Cut] = ()) -> np.ndarray:
    """The parameter vector (mm): radii, max_strain, weights and floors per margin, cut slots.

    ``cuts``: at most :data:`N_CUTS` :class:`~cagegrasp.kinematics.soft_sound.Cut`
    (point in its finger's frame, mm, and its body), each switching on its row.
    """
    if len(cuts) > N_CUTS:
        raise ValueError(f"at most {N_CUTS} cuts, got {len(cuts)}")
    lay = P_LAYOUT
    p = np.zeros(lay.size)
    p[lay.r_min], p[lay.r_max], p[lay.max_strain] = r_min, r_max, max_strain
    p[lay.weights], p[lay.floors] = weights, floors
    for j, c in enumerate(cuts):
        slot = p[lay.cut(j)]   # a view: point (3), flag, one-hot body
        slot[:3] = c.point
        slot[3] = 1.0
        slot[4 + c.body] = 1.0
    return p
