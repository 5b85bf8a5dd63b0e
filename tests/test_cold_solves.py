"""The cold solve's safeguards (optimize/local.py ``solve_mode``, optimize/evaluate.py
``GRID_CHAIN_SAMPLES``) against independent scans.

* A tie-break stage that reaches the iteration limit on a flat optimum is solved once
  more from its last point. In maeda2012 at 42.9 mm the last stage (``tip``, with
  ``side`` at the cap and ``soft_sound`` and ``fit`` tied and fixed) did not converge in
  150 iterations, and the tie-break kept the previous stage's point (tip 8.085 mm);
  restarted it converges. Its ``tip`` must reach what a scan of the reference path
  finds among the poses whose three smaller margins are as good as the answer's, at
  the answer's ``q1`` and foam (a subset of the poses the stage may move to: the
  scan's best is a lower bound of the stage's optimum).
* The coarse grid reads the on-axis envelope on fewer heights; its ``S_axis`` must
  still be an upper bound of the on-axis clearance (so the grid's soft margins are
  lower bounds, which the capped search needs): at every valid cell of both bundled
  designs it is at least the largest clearance on a dense sampling of the axis
  (2049 heights), itself a lower bound of the maximum.
"""

from __future__ import annotations

import numpy as np
import pytest

from cagegrasp.design.conditions import margins, slots
from cagegrasp.design.hand import load_design
from cagegrasp.kinematics.backend import NP
from cagegrasp.kinematics.quantities import batch_quantities
from cagegrasp.kinematics.soft_sound import axis_distances
from cagegrasp.optimize.global_search import grid_table
from cagegrasp.optimize.optimizer import optimize
from cagegrasp.optimize.pieces import numeric_parts

STEP_DEG = 0.02   #: the scan's q2 step: tip is smooth in q2, the scan's loss is ~1e-6 mm
SCAN_TOL = 1e-4   #: mm: the answer may be below the scan's best by at most this
LEX_TOL = 1e-6    #: mm: a scanned pose is as good as the answer in a margin within this
DENSE = 2049      #: heights of the dense on-axis sampling
BOUND_TOL = 1e-9  #: mm: the certificate may be below the sampled clearance by rounding only


def test_restarted_last_stage_reaches_the_scanned_best_tip():
    design = load_design("maeda2012")
    res = optimize(design, r_min=42.9, r_max=42.9, certify=False)   # the sound condition
    mine = sorted(slots(dict(res.margins), "sound").values())
    q2 = np.arange(design.q2_limits[0], design.q2_limits[1] + 1e-9, STEP_DEG)
    b = batch_quantities(design, np.full(q2.shape, res.q1), q2, np.full(q2.shape, res.foam))
    m = slots(margins(42.9, 42.9, b.d_tip, b.L, b.D, b.a, b.R_fit, b.S_axis), "sound")
    ms = np.sort(np.vstack(list(m.values())), axis=0)
    ok = b.applicable & b.collision_free
    for k in range(3):
        ok &= ms[k] >= mine[k] - LEX_TOL
    assert ok.sum() > 10
    best = ms[3][ok].max()
    assert best > mine[2] + 0.5   # the last stage has work to do (8.59 against 7.90 mm)
    assert mine[3] >= best - SCAN_TOL


@pytest.mark.parametrize("name", ["maeda2012", "compact_gripper"])
def test_grid_axis_clearance_is_an_upper_bound(name):
    design = load_design(name)
    table = grid_table(design, design.max_strain)
    fq = table.fq
    idx = np.flatnonzero(fq.applicable & fq.collision_free)
    assert idx.size > 100
    npp = numeric_parts(design, table.q1[idx], table.q2[idx])
    foam = table.foam[idx]
    soft = tuple(rc.with_half_thickness(design.half_thickness + foam) for rc in npp.soft_axes)
    z = np.linspace(0.0, 1.0, DENSE)[:, None] * fq.h_open[idx][None, :]
    clearance = np.min(np.stack(axis_distances(z, soft, npp.knuckles, NP)), axis=0).max(axis=0)
    assert np.all(fq.S_axis[idx] >= clearance - BOUND_TOL)
    # the bound is tight where the envelope's pieces are long (most cells): within 0.1 mm
    assert np.mean(fq.S_axis[idx] - clearance <= 0.1) > 0.9
