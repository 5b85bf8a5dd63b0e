"""A mode's solve without the rows that constrain nothing (optimize/nlp.py ``row_solver``).

A solve keeps only the rows with a finite bound. Its answer must still be a KKT point
of the whole NLP: with the returned multipliers (zero on every free row), the gradient
of the Lagrangian over ``x``, computed here from the whole NLP's Jacobian
(``nlp.jac_g``, every row), must vanish, and a row with a multiplier must be at its
bound (complementarity). And from the same start it must reach the optimum that IPOPT reaches on the whole
NLP (a solver of every row built here, the free ones with infinite bounds).

``nlp.jac_g`` and ``nlp.hess_l`` are made by CasADi's ``Function.factory``, not taken from
a solver of the whole NLP: they must be the functions IPOPT's own interface makes
(``nlpsol``'s ``nlp_jac_g``, ``nlp_hess_l``), value for value and bit for bit.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from cagegrasp.design.hand import load_design
from cagegrasp.kinematics.parametric import template_key
from cagegrasp.optimize import optimizer
from cagegrasp.optimize.global_search import best_cells
from cagegrasp.optimize.local import solve_mode
from cagegrasp.optimize.nlp import IPOPT_OPTS, X_INDEX, build_nlp, mode_bounds, nlp_problem, params, solve_rows
from cagegrasp.optimize.problem import make_request

STATIONARY = 1e-7   #: max |d Lagrangian / dx| (IPOPT's tolerance is 1e-9, scaled)
COMPLEMENTARY = 1e-8   #: max |multiplier| x distance of the row to its nearer bound (mm)
SAME_M = 1e-7       #: mm: the two solves' optima


@pytest.mark.parametrize("name,r_min,r_max", [("maeda2012", 50.0, 55.0), ("compact_gripper", 22.0, 26.0)])
def test_row_solve_is_a_kkt_point_of_the_whole_nlp(name, r_min, r_max):
    req = make_request(load_design(name), None, r_min, r_max)
    nlp, table, M = optimizer._setup(req, 150)
    p = params(req.r_min, req.r_max, req.max_strain)
    cells = best_cells(table, req.r_min, req.r_max, req.foam_bounds, condition=req.condition)
    starts = optimizer._cell_starts(req, nlp, table, cells, M.min(axis=0))[:3]
    assert starts
    ipopt = _whole(req.design)
    for mode, x0 in starts:
        lbx, ubx, lbg, ubg = mode_bounds(nlp, mode, req.foam_bounds, p)
        keep = solve_rows(lbg, ubg)
        assert 0 < keep.size < nlp.n_g   # some rows are dropped
        sol = solve_mode(nlp, mode, x0, p, req.foam_bounds)
        assert sol.converged, sol.status
        free = np.ones(nlp.n_g, bool)
        free[keep] = False
        assert np.all(np.isinf(lbg[free]) & np.isinf(ubg[free]))
        assert np.all(sol.lam_g[free] == 0.0)
        g, jac = (np.asarray(a) for a in nlp.jac_g(sol.x, nlp.full_p(p)))
        g = g.ravel()
        grad_f = np.zeros(sol.x.size)
        grad_f[X_INDEX["m"]] = -1.0          # the objective: max m, i.e. min -m
        lagrangian = grad_f + jac.T @ sol.lam_g + sol.lam_x
        assert np.abs(lagrangian).max() <= STATIONARY
        gap = np.minimum(np.abs(g - lbg), np.abs(g - ubg))
        assert np.any(sol.lam_g != 0.0)
        assert np.max(np.abs(sol.lam_g) * np.where(np.isfinite(gap), gap, 0.0)) <= COMPLEMENTARY
        whole = ipopt(x0=np.clip(x0, lbx, ubx), p=nlp.full_p(p), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        assert ipopt.stats()["success"]
        assert abs(float(whole["x"][X_INDEX["m"]]) - sol.m) <= SAME_M


def _whole(design):
    """IPOPT on the structure's whole NLP (every row), with the library's options."""
    prob, _ = nlp_problem(*template_key(design))
    return ca.nlpsol("whole", "ipopt", prob, dict(IPOPT_OPTS, **{"ipopt.max_iter": 150}))


@pytest.mark.parametrize("name", ["maeda2012", "compact_gripper"])
def test_the_tests_functions_are_ipopts_own(name):
    design = load_design(name)
    nlp, ipopt = build_nlp(design), _whole(design)
    own_jac, own_hess = ipopt.get_function("nlp_jac_g"), ipopt.get_function("nlp_hess_l")
    assert nlp.jac_g.sparsity_out(1) == own_jac.sparsity_out(1)
    assert nlp.hess_l.sparsity_out(0) == own_hess.sparsity_out(0)
    rng = np.random.default_rng(3)
    nx, n_p = nlp.jac_g.size1_in(0), nlp.jac_g.size1_in(1)
    for _ in range(50):
        x, p, lam_g = rng.normal(size=nx), rng.normal(size=n_p), rng.normal(size=nlp.n_g)
        lam_f = float(rng.normal())
        for a, b in zip(nlp.jac_g(x, p), own_jac(x, p)):
            assert np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)
        assert np.array_equal(np.asarray(nlp.hess_l(x, p, lam_f, lam_g)),
                              np.asarray(own_hess(x, p, lam_f, lam_g)), equal_nan=True)
