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
    n, h = 25, 1e-6
    q1, q2, fm = random_poses(d, n, seed=2)
    x = np.column_stack([q1 * RAD, q2 * RAD, fm])  # (n, 3): rad, rad, mm
    # every perturbed point of every pose in one numeric batch: steps -2h, -h, +h, +2h
    steps = np.array([-2.0, -1.0, 1.0, 2.0]) * h
    pts = x[:, None, None, :] + steps[None, :, None, None] * np.eye(3)[None, None, :, :]
    flat = pts.reshape(-1, 3)
    b = batch_quantities(d, flat[:, 0] / RAD, flat[:, 1] / RAD, flat[:, 2])
    vals = np.stack([getattr(b, k) for k in OUTPUTS], axis=-1).reshape(n, 4, 3, len(OUTPUTS))
    fd1 = (vals[:, 2] - vals[:, 1]) / (2 * h)  # (n, 3 vars, outputs)
    fd2 = (vals[:, 3] - vals[:, 0]) / (4 * h)
    J = np.stack([np.asarray(jac(xi[:2], xi[2])) for xi in x])  # (n, outputs, 3 vars)
    J = np.transpose(J, (0, 2, 1))
    smooth = np.abs(fd1 - fd2) < 1e-4 * (1 + np.abs(fd1))  # no kink within 2h
    assert np.isfinite(J).all()
    assert np.allclose(J[smooth], fd1[smooth], rtol=1e-5, atol=1e-4)
    assert smooth.mean() > 0.8


def test_functions_are_cached():
    d = load_design("maeda2012")
    assert quantities_function(d) is quantities_function(d)
    assert fit_function(d) is fit_function(d)
