"""The exact grasp range of a disc against three disc robots (Section III), in mm.

The planar case of docs/geometry.md section 6: a disc object of radius ``R``
among three robots, each a rigid disc of radius ``r_rigid`` inside a concentric
soft disc of radius ``r_soft`` (Fig. 3a, 4). With ``f`` the distance to the
rigid discs and ``f'`` the distance to the soft ones, the object is caged for
``R`` in ``(E, F]`` and grasped for ``R`` in ``(max(E, S), F]``, where ``E`` is the
escape value of the anchor, ``F = sup_Q f`` and ``S = sup_Q f'`` over the cage
pocket ``Q`` (:mod:`cagegrasp.kinematics.exact.core`). The anchor is the point
of the triangle of centres farthest from the rigid discs: the object is placed
between the robots (condition (6)). The paper's appendix shows that condition
(21) is exact here; ``tests/test_exact.py`` checks the two against each other.

The grid covers the bounding box of the rigid discs with a margin; outside that
box the escape value is the distance itself (moving away from the box along an
axis never brings a disc closer), so its boundary nodes are the distant ones.
"""

from __future__ import annotations

import numpy as np

from cagegrasp.design.planar import DiscSystem
from cagegrasp.design.validate import check_tolerance
from cagegrasp.exceptions import InvalidParameterError
from cagegrasp.kinematics.exact.budget import make_budget
from cagegrasp.kinematics.exact.core import CageProblem, solve
from cagegrasp.kinematics.exact.distance import DiscSet
from cagegrasp.kinematics.exact.hand import ExactResult, result_from_figures
from cagegrasp.tolerances import EXACT_TOLERANCE_2D

ANCHOR_SAMPLES = 80  #: barycentric samples per side when searching the anchor


def _anchor(centres: np.ndarray, rigid: DiscSet) -> np.ndarray:
    """The point of the centres' triangle farthest from the rigid discs (sampled, zoomed)."""
    n = ANCHOR_SAMPLES
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    keep = i + j <= n
    u, v = i[keep] / n, j[keep] / n
    pts = centres[0] + u[:, None] * (centres[1] - centres[0]) + v[:, None] * (centres[2] - centres[0])
    best = pts[np.argmax(rigid.at_points(pts))]
    span = np.ptp(centres, axis=0).max() / n
    inv = np.linalg.inv(np.stack([centres[1] - centres[0], centres[2] - centres[0]], axis=1))
    value = float(rigid.at_points(best[None])[0])
    for _ in range(200):  # pattern search in the triangle: move while it improves, else zoom
        g = np.linspace(-span, span, 21)
        cand = best + np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
        bary = (cand - centres[0]) @ inv.T
        cand = cand[(bary >= 0).all(axis=1) & (bary.sum(axis=1) <= 1)]
        vals = rigid.at_points(cand)
        if vals.max() > value + 1e-12:  # tol-ok: an improvement above float64 rounding (mm)
            best, value = cand[np.argmax(vals)], float(vals.max())
        else:
            span /= 4.0
        if span < 1e-6:  # tol-ok: mm, the search step below any tolerance the check takes
            break
    return best


def disc_problem(system: DiscSystem) -> CageProblem:
    """The cage of the three disc robots, on the bounding box of the rigid discs."""
    centres = system.centres()
    rigid = DiscSet(centres, system.r_rigid)
    soft = DiscSet(centres, system.r_soft)
    lower = centres.min(axis=0) - system.r_rigid
    upper = centres.max(axis=0) + system.r_rigid

    def seeds(grid, f):
        x, y = grid.axes()
        out_x = (x < lower[0]) | (x > upper[0])
        out_y = (y < lower[1]) | (y > upper[1])
        return np.broadcast_to(out_x[:, None] | out_y[None, :], f.shape)

    return CageProblem(2, rigid, rigid, soft, seeds, _anchor(centres, rigid), lower, upper,
                       (2, 2), (2, 2))


def exact_grasp_range_2d(system: DiscSystem, tolerance: float = EXACT_TOLERANCE_2D, *,
                         method: str = "refined", max_memory: float | None = None,
                         max_seconds: float | None = None) -> ExactResult:
    """The exact grasp range of a disc object among the three robots of ``system`` (mm).

    Args:
        system: the robots (radii and centre distances, mm).
        tolerance: the wanted error bound (mm).
        method: ``"refined"`` (coarse-to-fine) or ``"full"`` (the plain uniform
            grid at the same fine spacing, the benchmark baseline).
        max_memory, max_seconds: the resource budget (bytes, s; default 2 GiB
            and 60 s; :mod:`cagegrasp.kinematics.exact.budget`).

    Returns:
        An :class:`~cagegrasp.kinematics.exact.hand.ExactResult`; the fit end uses the
        rigid discs (the planar robots have no incompressible foam).
    """
    if not isinstance(system, DiscSystem):
        raise InvalidParameterError("system", system, f"must be a DiscSystem, not {type(system).__name__}")
    tolerance = check_tolerance(tolerance)
    budget = make_budget(max_memory, max_seconds)
    out = result_from_figures(solve(disc_problem(system), tolerance, method, budget))
    out.info["tolerance"] = tolerance
    return out
