"""The parametric kinematics (design lengths as inputs): equal to the per-design build.

:mod:`cagegrasp.kinematics.parametric` builds finger 0's parts once per hand
structure with the lengths as a design vector; the per-design path
(:func:`cagegrasp.kinematics.casadi_quantities.symbolic_parts`) bakes the
Pinocchio model's placements in as constants. Both must give the same parts for
every design of the structure, including designs the template was not built from.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest
from test_optimize import GRID_TOL, grid_optimum

from cagegrasp.design.hand import load_design
from cagegrasp.kinematics import casadi_quantities as cq
from cagegrasp.kinematics import parametric as par
from cagegrasp.kinematics.quantities import check_pose
from cagegrasp.optimize.nlp import build_nlp
from cagegrasp.optimize.optimizer import optimize


def _flat(parts):
    out = []
    for rc in parts.rigid + parts.soft_axes:
        out += [rc.cr, rc.cz, rc.ar, rc.az, rc.nr, rc.nz, rc.hs, rc.ht]
    for dc in parts.knuckles:
        out += [dc.cr, dc.cz, dc.radius]
    return ca.vertcat(*[ca.SX(o) for o in out])


def _variant():
    """A design of the same structure with other lengths (not a bundled file)."""
    d = load_design("maeda2012")
    return dataclasses.replace(d, name="variant", finger_base_radius=66.0,
                               link_lengths=(45.0, 58.0, 47.0), link_thickness=15.0,
                               link_width=30.0, foam=12.0)


DESIGNS = [load_design("maeda2012"), load_design("compact_gripper"), _variant()]


@pytest.mark.parametrize("design", DESIGNS, ids=lambda d: d.name)
def test_parametric_parts_equal_the_per_design_build(design):
    q, d, parts, sc = par.parametric_parts(design)
    f_par = ca.Function("par", [q, d], [_flat(parts), ca.vertcat(sc.half_thickness, sc.link_width,
                                                                sc.finger_base_radius, sc.link_lengths[0])])
    q0, parts0 = cq.symbolic_parts(design)
    f_own = ca.Function("own", [q0], [_flat(parts0)])
    dv = par.design_vector(design)
    rng = np.random.default_rng(7)
    for _ in range(20):
        qq = np.radians([rng.uniform(*design.q1_limits), rng.uniform(*design.q2_limits)])
        a, s = f_par(qq, dv)
        assert np.abs(np.asarray(a) - np.asarray(f_own(qq))).max() < 1e-12
    assert np.asarray(s).ravel().tolist() == [design.half_thickness, design.link_width,
                                              design.finger_base_radius, design.link_lengths[0]]


def test_one_structure_one_solver():
    a, b, c = DESIGNS
    assert par.structure(a) == par.structure(b) == par.structure(c)
    assert build_nlp(a).jac_g is build_nlp(b).jac_g is build_nlp(c).jac_g
    assert build_nlp(a).hess_l is build_nlp(b).hess_l is build_nlp(c).hess_l
    assert not np.array_equal(build_nlp(a).dvec, build_nlp(c).dvec)


def test_variant_design_optimum_is_confirmed_by_check():
    """A design the shared solver was not built from: its optimum's margins are the
    reference's at the returned pose (the reference builds its own Pinocchio model)."""
    design = _variant()
    res = optimize(design, r_min=36.0, r_max=39.0)
    assert res.status == "optimal"
    assert res.margin >= grid_optimum(design, 36.0, 39.0) - GRID_TOL
    ref = check_pose(design, res.q1, res.q2, r_min=36.0, r_max=39.0, foam=res.foam)
    for k in ("tip", "side", "soft", "fit"):
        assert res.margins[k] == pytest.approx(ref.margins[k], abs=1e-9)
