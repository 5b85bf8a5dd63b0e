"""The symbolic path (CasADi FK + backend-neutral geometry) against the numeric one.

Both run the same geometry lines; what differs is the kinematics (our CasADi
tree walk against Pinocchio) and the backend. Derivatives are CasADi's exact
ones, checked against central finite differences of the numeric (Pinocchio) path.
"""

import math

import casadi as ca
import numpy as np
import pytest

from cagegrasp.design.hand import load_design
from cagegrasp.kinematics.casadi_quantities import OUTPUTS, fit_function, quantities_function
from cagegrasp.kinematics.quantities import batch_quantities

RAD = math.pi / 180


@pytest.fixture(scope="module", params=["maeda2012", "compact_gripper"])
def setup(request):
    d = load_design(request.param)
    return d, quantities_function(d), fit_function(d)


def random_poses(d, n, seed):
    rng = np.random.default_rng(seed)
    q1 = rng.uniform(*d.q1_limits, n)
    q2 = rng.uniform(*d.q2_limits, n)
    foam = rng.uniform(*d.foam_bounds, n)
    return q1, q2, foam


def test_symbolic_equals_numeric(setup):
    d, f, g = setup
    q1, q2, foam = random_poses(d, 60, seed=1)
    b = batch_quantities(d, q1, q2, foam)
    out = f.map(q1.size)(np.vstack([q1, q2]) * RAD, foam[None, :])
    for k, name in enumerate(OUTPUTS):
        assert np.abs(np.asarray(out[k]).ravel() - getattr(b, name)).max() < 1e-9, name
    fit = g.map(q1.size)(np.vstack([q1, q2]) * RAD, foam[None, :], d.max_strain, b.z_fit[None, :])
    assert np.abs(np.asarray(fit).ravel() - b.R_fit).max() < 1e-9


def test_derivatives_against_finite_differences(setup):
    d, f, _ = setup
    q = ca.SX.sym("q", 2)
    foam = ca.SX.sym("foam")
    outs = f(q, foam)
    jac = ca.Function("J", [q, foam], [ca.jacobian(ca.vertcat(*outs), ca.vertcat(q, foam))])
    q1, q2, fm = random_poses(d, 25, seed=2)
    h = 1e-6
    checked = 0
    for a, b_, c in zip(q1, q2, fm):
        x = np.array([a * RAD, b_ * RAD, c])
        J = np.asarray(jac(x[:2], x[2]))

        def num(xx):
            qq = batch_quantities(d, xx[0] / RAD, xx[1] / RAD, xx[2])
            return np.array([float(getattr(qq, k)) for k in OUTPUTS])

        for j in range(3):
            e = np.zeros(3)
            e[j] = h
            fd1 = (num(x + e) - num(x - e)) / (2 * h)
            fd2 = (num(x + 2 * e) - num(x - 2 * e)) / (4 * h)
            smooth = np.abs(fd1 - fd2) < 1e-4 * (1 + np.abs(fd1))  # no kink within 2h
            assert np.allclose(J[smooth, j], fd1[smooth], rtol=1e-5, atol=1e-4)
            checked += int(smooth.sum())
    assert checked > 0.8 * 25 * 3 * len(OUTPUTS)


def test_functions_are_cached():
    d = load_design("maeda2012")
    assert quantities_function(d) is quantities_function(d)
    assert fit_function(d) is fit_function(d)
