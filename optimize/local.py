"""Local solves of the NLP in one mode: start points, IPOPT/SQP calls, the lexicographic tie-break.

Tie-break (flat optima, hand-geometry.md section 5): after ``max m`` the
margins whose constraints carry the multiplier mass (``sum |lambda| dg/dt_k >
0``: they block ``m``) are fixed at the optimum, and ``m`` is maximised again
over the remaining margins; repeated until every margin is fixed. The result
maximises the smallest margin, then the next smallest, and so on
(lexicographic max-min), within the mode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cagegrasp.design.conditions import MARGIN_NAMES
from cagegrasp.optimize.evaluate import fast_quantities
from cagegrasp.optimize.nlp import DEG, NLP, X_NAMES, mode_bounds, params
from cagegrasp.optimize.pieces import Mode, numeric_parts

SHARE_TOL = 1e-6     #: multiplier share above which a margin blocks m
LEX_SLACK = 1e-7     #: mm a fixed margin may give up in a later stage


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
                max_strain: float, margin: float, z_fit: float | None = None) -> np.ndarray:
    """An initial ``x`` at a pose (deg) for a mode: auxiliaries from the geometry there.

    ``z_fit``: the fit sphere's centre height (mm) if known (a grid cell's), else computed.
    """
    d = nlp.design
    npp = numeric_parts(d, q1_deg, q2_deg)
    if z_fit is None:
        z_fit = float(fast_quantities(d, q1_deg, q2_deg, foam, max_strain).z_fit[0])
    pts = {k: (float(v[0][0]), float(v[1][0])) for k, v in npp.pts.items()}
    u, eta = pts[mode.peak][0], (0.0 if mode.peak == "B" else pts[mode.peak][1])
    rho_s = u
    if mode.soft is not None:
        rc = npp.soft_axes[mode.soft]
        rho_s = float(rc.cr[0]) - d.half_thickness - foam
    z = float(z_fit)
    r_eff = d.half_thickness + (1.0 - max_strain) * foam
    phis = []
    for rc in npp.soft_axes:
        cr, cz, ar, az, nr, nz = (float(getattr(rc, k)[0]) for k in ("cr", "cz", "ar", "az", "nr", "nz"))
        dr, dz = -cr, z - cz
        s = min(max(dr * ar + dz * az, -float(rc.hs[0])), float(rc.hs[0]))
        t = min(max(dr * nr + dz * nz, -r_eff), r_eff)
        vr, vz = -cr - s * ar - t * nr, z - cz - s * az - t * nz
        if math.hypot(vr, vz) < 1e-9:
            vr, vz = -nr, -nz
        phis.append(math.atan2(vz, vr) % (2.0 * math.pi))
    psis = [math.atan2(z - float(dc.cz[0]), -float(dc.cr[0])) % (2.0 * math.pi) for dc in npp.knuckles]
    x0 = [q1_deg * DEG, q2_deg * DEG, foam, margin, u, eta, rho_s, z, *phis, *psis]
    assert len(x0) == len(X_NAMES)
    return np.array(x0, dtype=float)


def solve_mode(nlp: NLP, mode: Mode, x0, p, foam_bounds, warm: "LocalSolution | None" = None
               ) -> LocalSolution:
    """One solve in ``mode`` from ``x0``; ``converged`` only on the solver's success.

    ``warm``: a neighbouring solution whose multipliers start the solver (with
    :func:`~cagegrasp.optimize.nlp.build_warm_nlp`'s solver).
    """
    lbx, ubx, lbg, ubg = mode_bounds(nlp, mode, foam_bounds)
    x0 = np.clip(np.asarray(x0, float), lbx, ubx)
    fn = nlp.ipopt
    extra = {} if warm is None else dict(lam_x0=warm.lam_x, lam_g0=warm.lam_g)
    with nlp.lock:
        res = fn(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **extra)
        st = fn.stats()
    x = np.asarray(res["x"]).ravel()
    ok = bool(st.get("success", False))
    status = str(st.get("return_status", "unknown"))
    if ok:  # the solver's claim is checked: bounds and rows within tolerance
        g = np.asarray(res["g"]).ravel()
        viol = max(float(np.max(lbg - g, initial=0.0)), float(np.max(g - ubg, initial=0.0)))
        ok = viol <= 1e-6
        status = status if ok else f"{status} (constraint violation {viol:.2e})"
    return LocalSolution(x, np.asarray(res["lam_x"]).ravel(), np.asarray(res["lam_g"]).ravel(),
                         float(x[3]), ok, status, int(st.get("iter_count", 0)), mode)


def blocking(nlp: NLP, sol: LocalSolution, free: list[str]) -> list[str]:
    """The free margins whose rows carry the multiplier mass of ``max m``."""
    shares = {k: sum(abs(sol.lam_g[i]) * c for i, c in nlp.family[k]) for k in free}
    out = [k for k in free if shares[k] > SHARE_TOL]
    return out or [max(free, key=lambda k: shares[k])]


def lexicographic(nlp: NLP, sol: LocalSolution, r_min: float, r_max: float, max_strain: float,
                  foam_bounds) -> tuple[LocalSolution, int]:
    """Refine a converged solution by the lexicographic tie-break (module docstring).

    Returns the final stage's solution (its ``m`` is the first stage's optimum)
    and the total iterations. A stage that fails to converge ends the refinement
    with the last converged stage.
    """
    free = list(MARGIN_NAMES)
    weights, floors = {k: 1.0 for k in free}, {k: 0.0 for k in free}
    current, its, m_star = sol, 0, sol.m
    while True:
        for k in blocking(nlp, current, free):
            free.remove(k)
            weights[k], floors[k] = 0.0, current.m - LEX_SLACK
        if not free:
            break
        p = params(r_min, r_max, max_strain, [weights[k] for k in MARGIN_NAMES],
                   [floors[k] for k in MARGIN_NAMES])
        nxt = solve_mode(nlp, current.mode, current.x, p, foam_bounds)
        its += nxt.iterations
        if not nxt.converged:
            break
        current = nxt
    return LocalSolution(current.x, current.lam_x, current.lam_g, m_star, True, sol.status,
                         sol.iterations, sol.mode), its
