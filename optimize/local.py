"""Local solves of the NLP in one mode: start points, IPOPT/SQP calls, the lexicographic tie-break.

Tie-break (flat optima, docs/geometry.md section 5): after ``max m`` the
margins whose constraints carry the multiplier mass (``sum |lambda| dg/dt_k >
0``: they block ``m``) are fixed at the optimum, and ``m`` is maximised again
over the remaining margins; repeated until every margin is fixed. The result
maximises the smallest margin, then the next smallest, and so on
(lexicographic max-min), within the mode. A stage whose point is pinned (as
many independent strongly active rows as variables: :func:`pinned`), or a
strict optimum where a later stage could only spend the slack its fixed margins
are given (second order: :func:`strict_optimum`), ends the refinement. The later
stages are solved with :func:`~cagegrasp.optimize.nlp.build_lex_nlp`'s options
(:data:`~cagegrasp.optimize.nlp.LEX_OPTS`: the fixed margins' rows make their
multipliers degenerate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from cagegrasp.design.conditions import MARGIN_NAMES
from cagegrasp.kinematics import geometry as geo
from cagegrasp.kinematics.soft_sound import axis_certificate
from cagegrasp.optimize.evaluate import fast_quantities
from cagegrasp.optimize.nlp import (
    DEG,
    K_CHAIN,
    NLP,
    X_NAMES,
    build_lex_nlp,
    mode_bounds,
    params,
    row_solver,
    solve_rows,
)
from cagegrasp.optimize.pieces import Mode, numeric_parts
from cagegrasp.tolerances import (
    AGREE,
    CURVATURE_MIN,
    JAC_ZERO,
    LENGTH_EPS,
    LEX_SLACK,
    PIN_LAM,
    RANK_REL,
    ROW_VIOL,
    SHARE_TOL,
    SKIP_TOL,
)

if TYPE_CHECKING:
    from collections.abc import Sequence

    from cagegrasp.kinematics.soft_sound import Chain, Cut


@dataclass(frozen=True)
class LocalSolution:
    """One converged (or not) local solve."""

    x: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    m: float
    converged: bool
    status: str
    iterations: int
    mode: Mode

    @property
    def q1(self) -> float:
        return float(self.x[0] / DEG)

    @property
    def q2(self) -> float:
        return float(self.x[1] / DEG)

    @property
    def foam(self) -> float:
        return float(self.x[2])


def start_point(nlp: NLP, mode: Mode, q1_deg: float, q2_deg: float, foam: float,
                max_strain: float, margin: float, z_fit: float | None = None,
                chain: Chain | None = None) -> np.ndarray:
    """An initial ``x`` at a pose (deg) for a mode: auxiliaries from the geometry there.

    ``z_fit``: the fit sphere's centre height (mm) if known (a grid cell's), else computed;
    ``chain``: the pose's on-axis chain at this foam if known
    (:func:`~cagegrasp.optimize.evaluate.fast_quantities` with ``chains``), else computed.
    """
    d = nlp.design
    npp = numeric_parts(d, q1_deg, q2_deg)
    if z_fit is None:
        z_fit = float(fast_quantities(d, q1_deg, q2_deg, foam, max_strain).z_fit[0])
    pts = {k: (float(v[0][0]), float(v[1][0])) for k, v in npp.pts.items()}
    u, eta = pts[mode.peak][0], (0.0 if mode.peak == "B" else pts[mode.peak][1])
    rho_s = u
    if mode.soft is not None:
        # inside the soft part at height eta, a quarter of the way from its inner boundary
        # r_lo(eta) to its axis: the rows hold at the start, off their bounds (IPOPT's
        # preference); the old start (rc.cr - ht - foam) broke them by up to 3.4 mm, and
        # total iterations over the benchmark cases went 556 -> 492 (boundary: 519)
        rc = npp.soft_axes[mode.soft]
        lo = float(np.asarray(geo.rect_r_lo(rc.with_half_thickness(d.half_thickness + foam),
                                            eta, geo.NP)).ravel()[0])
        ax = float(np.asarray(rc.axis_r_at(eta, geo.NP)).ravel()[0])
        rho_s = (lo + 0.25 * (ax - lo)) if lo < geo.BIG else float(rc.cr[0]) - d.half_thickness - foam
    z = float(z_fit)
    r_eff = d.half_thickness + (1.0 - max_strain) * foam
    phis = []
    for rc in npp.soft_axes:
        cr, cz, ar, az, nr, nz = (float(getattr(rc, k)[0]) for k in ("cr", "cz", "ar", "az", "nr", "nz"))
        dr, dz = -cr, z - cz
        s = min(max(dr * ar + dz * az, -float(rc.hs[0])), float(rc.hs[0]))
        t = min(max(dr * nr + dz * nz, -r_eff), r_eff)
        vr, vz = -cr - s * ar - t * nr, z - cz - s * az - t * nz
        if math.hypot(vr, vz) < LENGTH_EPS:
            vr, vz = -nr, -nz
        phis.append(math.atan2(vz, vr) % (2.0 * math.pi))
    psis = [math.atan2(z - float(dc.cz[0]), -float(dc.cr[0])) % (2.0 * math.pi) for dc in npp.knuckles]
    zc = [0.0] * K_CHAIN
    if mode.chain:  # the crossings of the pose's own chain, if it is the mode's
        top = mode.signs[2] == "+"
        h_open = pts["T2top" if top else "T2bot"][1]
        soft = tuple(rc.with_half_thickness(d.half_thickness + foam) for rc in npp.soft_axes)
        own = chain if chain is not None else axis_certificate(
            np.array([h_open]), soft, npp.knuckles, chains=True).chains[0]
        k = len(mode.chain) - 1
        hs = (list(own.heights) if own.bodies == mode.chain
              else list(np.linspace(0.0, h_open, k + 2)[1:-1]))
        zc[:k] = hs[:k]
    x0 = [q1_deg * DEG, q2_deg * DEG, foam, margin, u, eta, rho_s, z, *phis, *psis, *zc]
    assert len(x0) == len(X_NAMES)
    return np.array(x0, dtype=float)


def solve_mode(nlp: NLP, mode: Mode, x0: np.ndarray, p: np.ndarray, foam_bounds: tuple[float, float],
               warm: LocalSolution | None = None) -> LocalSolution:
    """One solve in ``mode`` from ``x0``; ``converged`` only on the solver's success.

    ``warm``: a neighbouring solution whose multipliers start the solver (with
    :func:`~cagegrasp.optimize.nlp.build_warm_nlp`'s solver). ``iterations`` counts every
    IPOPT call of the solve:

    * A cold or tie-break solve that reaches the iteration limit is solved once more from
      its last point. On a flat optimum IPOPT can wander, once ``m`` has converged, along
      the directions the rows leave free (the chain heights ``zc``, the separating angles
      ``phi``, ``psi``), the barrier parameter stuck near 1e-7, until the limit; restarted
      there (a fresh barrier parameter) it converged in 20 iterations (maeda2012 at
      42.9 mm, the tie-break's last stage: with :data:`~cagegrasp.optimize.nlp.COLD_OPTS`
      it had stopped there, the last margin 8.085 instead of 8.590 mm).
    * A cold solve (:data:`~cagegrasp.optimize.nlp.COLD_OPTS`) that converges to an ``m``
      below its start's (``x0``'s, a grid cell's or an evaluated solution's margin, by
      more than :data:`~cagegrasp.tolerances.AGREE`) is solved again from ``x0`` with
      :data:`~cagegrasp.optimize.nlp.IPOPT_OPTS` alone (the kind ``"plain"``), and the
      larger converged ``m`` is kept. Zero initial multipliers sent a few starts far
      downhill, to stationary points 30 to 97 mm below the start (5 of 240 cold solves of
      the 43 recorded requests and the 72 of a codesign grid over two keys; none between
      1e-6 and 29 mm below): maeda2012 with rho0 70 mm and 27 mm of foam at 40-45 mm
      reached a design margin of 1.600 instead of 2.560 mm.
    """
    lbx, ubx, lbg, ubg = mode_bounds(nlp, mode, foam_bounds, p)
    x0 = np.clip(np.asarray(x0, float), lbx, ubx)
    keep = solve_rows(lbg, ubg)  # the rows with a finite bound (row_solver)
    lbg, ubg = lbg[keep], ubg[keep]
    extra = {} if warm is None else dict(lam_x0=warm.lam_x, lam_g0=warm.lam_g[keep])
    rows, args = tuple(keep.tolist()), dict(p=nlp.full_p(p), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **extra)
    with nlp.lock:
        res, ok, status, its = _attempts(row_solver(nlp, rows), x0, args, 1 if nlp.kind == "warm" else 2)
        if nlp.kind == "cold" and ok and float(res["x"][3]) < x0[3] - AGREE:   # went downhill
            res2, ok2, status2, its2 = _attempts(row_solver(nlp, rows, "plain"), x0, args, 2)
            its += its2
            if ok2 and float(res2["x"][3]) > float(res["x"][3]):
                res, status = res2, status2
    x = np.asarray(res["x"]).ravel()
    lam_g = np.zeros(nlp.n_g)  # a free row's multiplier is zero (it constrains nothing)
    lam_g[keep] = np.asarray(res["lam_g"]).ravel()
    return LocalSolution(x, np.asarray(res["lam_x"]).ravel(), lam_g, float(x[3]), ok, status, its, mode)


def _attempts(fn, x0: np.ndarray, args: dict, tries: int) -> tuple[dict, bool, str, int]:
    """``(result, converged, status, iterations)`` of ``fn`` from ``x0``, solved again from its
    last point while it reaches the iteration limit (at most ``tries`` calls); converged only
    on the solver's success with every kept row within :data:`~cagegrasp.tolerances.ROW_VIOL`."""
    x, its = x0, 0
    for _ in range(tries):
        res = fn(x0=x, **args)
        st = fn.stats()
        its += int(st.get("iter_count", 0))
        x = np.asarray(res["x"]).ravel()
        status = str(st.get("return_status", "unknown"))
        if status != "Maximum_Iterations_Exceeded":
            break
    ok = bool(st.get("success", False))
    if ok:  # the solver's claim is checked: bounds and rows within tolerance
        g = np.asarray(res["g"]).ravel()
        viol = max(float(np.max(args["lbg"] - g, initial=0.0)), float(np.max(g - args["ubg"], initial=0.0)))
        ok = viol <= ROW_VIOL
        status = status if ok else f"{status} (constraint violation {viol:.2e})"
    return res, ok, status, its


def blocking(nlp: NLP, sol: LocalSolution, free: list[str]) -> list[str]:
    """The free margins whose rows carry the multiplier mass of ``max m``."""
    shares = {k: sum(abs(sol.lam_g[i]) * c for i, c in nlp.family[k]) for k in free}
    out = [k for k in free if shares[k] > SHARE_TOL]
    return out or [max(free, key=lambda k: shares[k])]


def pinned(nlp: NLP, sol: LocalSolution, p: np.ndarray, foam_bounds: tuple[float, float],
           active: tuple | None = None) -> bool:
    """Whether a converged stage's point is pinned: no later stage can move the pose.

    ``A``: the rows and bounds that are equalities or carry a multiplier above
    :data:`PIN_LAM` (strongly active), ``Y``: the variables but ``m`` that enter
    them. If the Jacobian of ``A`` over ``Y`` has full column rank and the pose
    and foam are among ``Y``, the next stage cannot move the pose: it keeps
    every row of ``A`` (a fixed margin's row loses ``m`` but keeps its gradient
    over ``Y``, its floor the value reached minus :data:`LEX_SLACK`) and
    maximises ``m``, which enters no row of ``A`` any more. At the KKT point
    ``sum_A lambda_i grad_Y c_i = 0`` (the objective depends on ``m`` only), with
    ``lambda_i`` of the sign of the active side, so a first-order feasible
    direction ``d`` (``grad c_i . d >= 0`` into every active inequality, ``= 0``
    along the equalities) has ``grad c_i . d = 0`` for every row of ``A``; full
    column rank leaves ``d = 0``. So the feasible set of the next stage near
    the point is within ``O(LEX_SLACK)`` of it (the variables outside ``Y``, fit
    directions of inactive parts, do not move the pose), the next stage could
    only change the margins by that much, and the stages are skipped. A
    nearly singular Jacobian (relative singular value below 1e-9) counts as not
    pinned: the stages run as before. ``active``: :func:`_active` of these arguments if
    the caller has it (:func:`lexicographic` computes it once for both tests).
    """
    _, _, J = active or _active(nlp, sol, p, foam_bounds)
    cols = np.flatnonzero(np.any(J != 0.0, axis=0))
    if not {0, 1, 2} <= set(cols.tolist()):
        return False
    Jy = J[:, cols]
    Jy = Jy / np.linalg.norm(Jy, axis=0)
    rows = np.linalg.norm(Jy, axis=1)
    Jy = Jy[rows > 0] / rows[rows > 0, None]
    if Jy.shape[0] < Jy.shape[1]:
        return False
    sv = np.linalg.svd(Jy, compute_uv=False)
    return bool(sv[-1] > RANK_REL * sv[0])


def _active(nlp: NLP, sol: LocalSolution, p, foam_bounds):
    """``(row mask, dg/dx, J)``: which rows are equalities or strongly active
    (:data:`PIN_LAM`), the rows' Jacobian, and ``J``: the Jacobian of those rows and of
    the active bounds over ``x``, the ``m`` column and entries below 1e-12 zeroed."""
    lbx, ubx, lbg, ubg = mode_bounds(nlp, sol.mode, foam_bounds, p)
    g_rows = (lbg == ubg) | (np.abs(sol.lam_g) > PIN_LAM)
    x_rows = (lbx == ubx) | (np.abs(sol.lam_x) > PIN_LAM)
    jac = np.asarray(nlp.jac_g(sol.x, nlp.full_p(p))[1])
    J = np.vstack([jac[g_rows], np.eye(jac.shape[1])[x_rows]])
    J[:, 3] = 0.0  # m
    J[np.abs(J) < JAC_ZERO] = 0.0
    return g_rows, jac, J


def strict_optimum(nlp: NLP, sol: LocalSolution, p: np.ndarray, foam_bounds: tuple[float, float], free: list[str],
                   fixed: list[str], active: tuple | None = None) -> bool:
    """Whether the next stage could gain at most :data:`SKIP_TOL` mm, to second order.

    :func:`pinned` at second order. With the ``m`` column dropped, the active
    rows' Jacobian ``J`` is singular at every optimum of ``max m`` (KKT: ``sum
    lambda_i grad c_i = 0`` over the other variables), so a vertex where as many
    rows as variables are active is never pinned at first order. Let ``Z`` span
    its null space (the directions keeping every active row stationary). If the
    second-order sufficient condition holds, ``Z^T (sum lambda_i Hess c_i) Z`` is
    positive definite with smallest eigenvalue ``w`` (IPOPT's signs:
    ``lambda_i <= 0`` on active lower bounds), the multiplier-weighted sum of the
    active rows falls like ``-w t^2 / 2`` along a unit ``z`` in ``Z``. The next
    stage lets each fixed margin's rows give up :data:`LEX_SLACK` (times the
    row's ``|d row / d t_k|``), so it can move at most ``t^2 <= 2 LEX_SLACK
    Lambda / w`` (``Lambda`` the sum of ``|lambda_i| |d row / d t_k|`` over those
    rows), and a free margin gains at most ``t`` times the norm of its rows'
    gradients projected on ``Z``. With zero slack the next stage could not move
    the point (a strict local maximum of ``m``): skipping it returns the exact
    lexicographic answer, whose fixed margins are higher than the stage's by up
    to the slack; the stage would only trade that slack for a gain below the
    bound in the free margins (maeda2012 at 50-55 and 60 mm: bounds 1.1e-3 and
    1.3e-3 mm, gains 6e-4 and 1e-3 mm). :data:`SKIP_TOL` (half the optimiser's
    0.01 mm tolerance) is the gain worth spending 1e-7 mm of the fixed margins
    for: an optimum that is strict but nearly flat is still refined. ``active``: as
    :func:`pinned`'s.
    """
    g_rows, jac, J = active or _active(nlp, sol, p, foam_bounds)
    cols = np.flatnonzero(np.any(J != 0.0, axis=0))  # Y: the variables of the active rows
    if not {0, 1, 2} <= set(cols.tolist()):
        return False
    Jy = J[:, cols]
    _, sv, vt = np.linalg.svd(Jy)
    rank = int(np.sum(sv > RANK_REL * max(sv[0], 1.0))) if sv.size else 0
    Z = vt[rank:].T
    if Z.shape[1] == 0:
        return True
    H = np.asarray(nlp.hess_l(sol.x, nlp.full_p(p), 0.0, sol.lam_g))
    H = H + H.T - np.diag(np.diag(H))  # the upper triangle IPOPT is given
    R = Z.T @ H[np.ix_(cols, cols)] @ Z
    w = float(np.linalg.eigvalsh(0.5 * (R + R.T)).min())
    if not w > CURVATURE_MIN:
        return False
    lam = sum(abs(sol.lam_g[i]) * c for k in fixed for i, c in nlp.family[k] if g_rows[i])
    t = math.sqrt(2.0 * LEX_SLACK * lam / w)
    gain = max((np.linalg.norm(Z.T @ jac[i, cols]) / c for k in free for i, c in nlp.family[k]),
               default=0.0)
    return t * gain <= SKIP_TOL


def lexicographic(nlp: NLP, sol: LocalSolution, r_min: float, r_max: float, max_strain: float,
                  foam_bounds: tuple[float, float], *, fixed: dict | None = None, m_star: float | None = None,
                  seen: set | None = None, cuts: Sequence[Cut] = ()) -> tuple[LocalSolution | None, int]:
    """Refine a converged solution by the lexicographic tie-break (module docstring).

    Args:
        sol: the solution to refine: a stage-1 solution (``max m``), or with
            ``fixed`` a later stage's.
        fixed: margins already fixed when ``sol`` was solved, name -> floor (mm);
            ``sol`` was solved with those weights 0 and floors.
        m_star: the design margin of the chain (default ``sol.m``).
        seen: states ``(mode, free margins, pose)`` already refined by another
            chain of the same request; a chain that reaches one stops and
            returns ``None`` (the other chain continues from the same point, to
            the solver's tolerance, with the same stages).

    Returns:
        The final stage's solution (its ``m`` is ``m_star``) or ``None``, and the
        total iterations. A stage that fails to converge ends the refinement
        with the last converged stage.
    """
    fixed = dict(fixed or {})
    free = [k for k in MARGIN_NAMES if k not in fixed]
    weights = {k: (0.0 if k in fixed else 1.0) for k in MARGIN_NAMES}
    floors = {k: fixed.get(k, 0.0) for k in MARGIN_NAMES}
    current, its = sol, 0
    m_star = sol.m if m_star is None else m_star
    p = params(r_min, r_max, max_strain, [weights[k] for k in MARGIN_NAMES],
               [floors[k] for k in MARGIN_NAMES], cuts)  # the parameters ``current`` was solved with
    while True:
        for k in blocking(nlp, current, free):
            free.remove(k)
            weights[k], floors[k] = 0.0, current.m - LEX_SLACK
        if not free:
            break
        act = _active(nlp, current, p, foam_bounds)   # shared by both tests (neither changes it)
        if pinned(nlp, current, p, foam_bounds, act) or strict_optimum(
                nlp, current, p, foam_bounds, free, [k for k in MARGIN_NAMES if k not in free], act):
            break
        if seen is not None:
            state = (current.mode, tuple(free), tuple(np.round(current.x[:3], 6)))
            if state in seen:
                return None, its
            seen.add(state)
        p = params(r_min, r_max, max_strain, [weights[k] for k in MARGIN_NAMES],
                   [floors[k] for k in MARGIN_NAMES], cuts)
        nxt = solve_mode(build_lex_nlp(nlp.design, nlp.max_iter), current.mode, current.x, p, foam_bounds)
        its += nxt.iterations
        if not nxt.converged:
            break
        current = nxt
    return LocalSolution(current.x, current.lam_x, current.lam_g, m_star, True, sol.status,
                         sol.iterations, sol.mode), its
