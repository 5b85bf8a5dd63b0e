"""The tie-break's later stages (docs/geometry.md section 5) against a brute-force scan.

Where the design margin is the side cap, the tie-break fixes ``side``, maximises
the next margin, fixes the margins that block it and maximises the rest again.
In these requests the second stage fixes ``soft_sound`` and ``fit`` together
(tied) and the last stage maximises ``tip``, the largest margin, alone; it must
reach what a scan of the reference path
(:func:`~cagegrasp.kinematics.quantities.batch_quantities`) finds among the poses
whose three smaller margins are as good as the answer's (the lexicographic
order), at the answer's ``q1`` and foam (a subset of the poses the stage may
move to, so the scan's best is a lower bound of the stage's optimum).
"""

from __future__ import annotations

import numpy as np
import pytest

from cagegrasp.design.conditions import margins, slots
from cagegrasp.design.hand import load_design
from cagegrasp.kinematics.quantities import batch_quantities
from cagegrasp.optimize.optimizer import optimize

STEP_DEG = 0.02   #: the scan's q2 step: tip is smooth in q2, the scan's loss is ~1e-6 mm
SCAN_TOL = 1e-4   #: mm: the answer may be below the scan's best by at most this
LEX_TOL = 1e-6    #: mm: a scanned pose is as good as the answer in a margin within this


# maeda2012 at 42.9 mm: its last stage needs the restart of a solve at the iteration limit
# (optimize/local.py solve_mode): without it the stage stops and the tip is 8.085 mm
@pytest.mark.parametrize("name,r_min,r_max", [("maeda2012", 40.0, 45.0), ("compact_gripper", 20.0, 20.0),
                                              ("maeda2012", 42.9, 42.9)])
def test_last_stage_reaches_the_scanned_best_third_margin(name, r_min, r_max):
    design = load_design(name)
    res = optimize(design, r_min=r_min, r_max=r_max, certify=False)   # the sound condition
    mine = sorted(slots(dict(res.margins), "sound").values())
    q2 = np.arange(design.q2_limits[0], design.q2_limits[1] + 1e-9, STEP_DEG)
    b = batch_quantities(design, np.full(q2.shape, res.q1), q2, np.full(q2.shape, res.foam))
    m = slots(margins(r_min, r_max, b.d_tip, b.L, b.D, b.a, b.R_fit, b.S_axis), "sound")
    ms = np.sort(np.vstack(list(m.values())), axis=0)
    ok = b.applicable & b.collision_free
    for k in range(3):
        ok &= ms[k] >= mine[k] - LEX_TOL
    assert ok.sum() > 10
    best = ms[3][ok].max()
    # the scan finds poses well above the tied pair (the last stage has work to do)
    assert best > mine[2] + 0.01
    assert mine[3] >= best - SCAN_TOL
