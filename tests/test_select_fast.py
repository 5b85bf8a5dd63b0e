"""select_pose's fast path against two independent evaluations of its answer.

(a) The reference path: the margins the fast path reports at its pose agree with
    :func:`cagegrasp.kinematics.quantities.batch_quantities` (Pinocchio, every
    candidate height) at that pose to 1e-5 mm (the fast evaluator's ``R_fit`` is a
    lower bound refined to about 1e-6 mm: 1.2e-6 mm seen; docs/geometry.md section 3).
(b) Today's evaluation of the three candidates: the two table nodes around ``c =
    R_min + R_max`` and their interpolation, evaluated together by ONE
    :func:`~cagegrasp.optimize.evaluate.fast_quantities` call, the best by
    optimize's lexicographic key: the fast path (which keeps the nodes'
    quantities from the table's build and evaluates the interpolation by the compiled
    one-pose Function of :mod:`cagegrasp.optimize.pose_function`) returns the same
    pose and margins to 1e-9 mm.
(c) At every returned pose, the compiled Function's quantities equal
    ``fast_quantities``' of that pose to 1e-9 mm.
"""

from __future__ import annotations

import numpy as np
import pytest

from cagegrasp.design.conditions import slots
from cagegrasp.design.hand import load_design
from cagegrasp.kinematics.quantities import batch_quantities
from cagegrasp.optimize.evaluate import fast_quantities
from cagegrasp.optimize.optimizer import all_margins_of, lex_key
from cagegrasp.optimize.problem import make_request
from cagegrasp.optimize.select import select_pose, selector


def _three_candidates(design, r_min, r_max):
    """``(q1, q2, margins)`` of the best of the three candidates, evaluated together."""
    tab = selector(design, design.max_strain).tables[design.foam]
    c = r_min + r_max
    k = min(int(np.searchsorted(tab.c, c, side="right")) - 1, tab.c.size - 2)
    t = (c - tab.c[k]) / (tab.c[k + 1] - tab.c[k])
    q1 = np.array([tab.q1[k], tab.q1[k + 1], tab.q1[k] + t * (tab.q1[k + 1] - tab.q1[k])])
    q2 = np.array([tab.q2[k], tab.q2[k + 1], tab.q2[k] + t * (tab.q2[k + 1] - tab.q2[k])])
    fq = fast_quantities(design, q1, q2, design.foam, design.max_strain)
    req = make_request(design, None, r_min, r_max, design.foam, None, None, "sound")
    best = max((j for j in range(3) if fq.applicable[j] and fq.collision_free[j]),
               key=lambda j: (lex_key(slots(all_margins_of(fq, req, j), "sound")), -j))
    return float(q1[best]), float(q2[best]), all_margins_of(fq, req, best)


@pytest.mark.parametrize("name, lo, hi", [("maeda2012", 38.5, 58.0), ("compact_gripper", 19.0, 29.0)])
def test_fast_answers_match_the_reference_and_todays_evaluation(name, lo, hi):
    design = load_design(name)
    rng = np.random.default_rng(3)
    checked = 0
    ev = selector(design, design.max_strain).evaluate
    for r_min, w in zip(rng.uniform(lo, hi, 12), rng.choice([0.0, 0.0, 2.0, 5.0], 12)):
        res = select_pose(design, r_min=float(r_min), r_max=float(r_min + w))
        if res.status != "certified":
            continue
        checked += 1
        q1, q2, m = _three_candidates(design, float(r_min), float(r_min + w))
        assert (res.q1, res.q2) == (q1, q2)
        for k, v in m.items():
            assert abs(res.margins[k] - v) <= 1e-9, (k, res.margins[k], v)
        ref = batch_quantities(design, np.array([res.q1]), np.array([res.q2]),
                               np.array([design.foam]), design.max_strain)
        req = make_request(design, None, float(r_min), float(r_min + w), design.foam, None, None,
                           "sound")
        for k, v in all_margins_of(ref, req, 0).items():
            assert abs(res.margins[k] - v) <= 1e-5, (k, res.margins[k], v)
        assert res.margins["fit"] <= all_margins_of(ref, req, 0)["fit"] + 1e-9  # a lower bound
        one = ev(res.q1, res.q2, design.foam, design.max_strain)
        fq = fast_quantities(design, [res.q1], [res.q2], design.foam, design.max_strain)
        assert one is not None
        for k in ("d_tip", "L", "D", "a", "R_fit", "S_axis"):
            assert abs(getattr(one, k) - float(getattr(fq, k)[0])) <= 1e-9, k
    assert checked >= 8
