"""The paper's quantities as cached CasADi Functions (the symbolic path).

Built from the CasADi forward kinematics of the hand's Pinocchio model
(:mod:`cagegrasp.kinematics.symbolic`) and the same backend-neutral geometry as
the numeric path (:mod:`cagegrasp.kinematics.geometry`), so both run the same
lines. Design parameters that vary (foam thickness, max_strain) are explicit
inputs of the Function, not constants baked into its graph.

Inputs are radians for the joint angles and millimetres for lengths: this is an
internal, solver-facing interface (the optimiser's decision variables).

``R_fit`` is a maximum over the fit sphere's height ``z``; symbolically it is
given as the clearance ``fit(q, foam, max_strain, z)`` at an explicit height
(the optimiser makes ``z`` a decision variable; ``R_fit = max_z fit``). Its
value at the numeric maximiser ``z_fit`` equals the numeric ``R_fit``.
"""

from __future__ import annotations

import functools

import casadi as ca

from cagegrasp.design.hand import HandDesign
from cagegrasp.kinematics import geometry as geo
from cagegrasp.kinematics.fit import fit_clearance
from cagegrasp.kinematics.hand_model import Parts, hand_model

OUTPUTS = ("d_tip", "h_open", "L", "h_star", "D", "a", "min_gap")


@functools.lru_cache(maxsize=16)
def symbolic_parts(design: HandDesign) -> tuple[ca.SX, Parts]:
    """``(q, parts)``: finger 0's parts as SX expressions of ``q = (q1, q2)`` (rad)."""
    q = ca.SX.sym("q", 2)
    return q, hand_model(design).symbolic_parts(q[0], q[1])


@functools.lru_cache(maxsize=16)
def quantities_function(design: HandDesign) -> ca.Function:
    """``f(q[2] rad, foam mm) -> (d_tip, h_open, L, h_star, D, a, min_gap)`` in mm.

    Exact (if_else) expressions: differentiable wherever the active candidate
    does not change, which is almost everywhere.
    """
    q, parts = symbolic_parts(design)
    foam = ca.SX.sym("foam")
    soft = parts.soft(design.half_thickness + foam)
    qs = geo.quantities(parts.rigid, parts.knuckles, soft, design.link_width, geo.CA)
    outs = [getattr(qs, k) for k in OUTPUTS]
    return ca.Function("quantities", [q, foam], outs, ["q", "foam"], list(OUTPUTS))


@functools.lru_cache(maxsize=16)
def fit_function(design: HandDesign) -> ca.Function:
    """``fit(q[2] rad, foam mm, max_strain, z mm)``: the fit clearance at height ``z`` (mm)."""
    q, parts = symbolic_parts(design)
    foam, ms, z = ca.SX.sym("foam"), ca.SX.sym("max_strain"), ca.SX.sym("z")
    eff = parts.effective(design.half_thickness + (1.0 - ms) * foam)
    val = fit_clearance(z, eff, parts.knuckles, geo.CA)
    return ca.Function("fit_clearance", [q, foam, ms, z], [val],
                       ["q", "foam", "max_strain", "z"], ["fit"])
