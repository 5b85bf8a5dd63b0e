"""The compiled one-pose evaluation (:mod:`cagegrasp.optimize.pose_function`) against two others.

(a) Today's numpy path, :func:`cagegrasp.optimize.evaluate.fast_quantities` (the same
    algorithm written with numpy arrays): every quantity a margin reads within 1e-9 mm
    and the same flags, at random poses, foams and strains of every bundled design, at
    the region boundaries (``q1 = 0``, ``q2 = 0``, ``q1 + q2 = 0``) and at the poses of
    the select_pose table.
(b) The reference path, :func:`cagegrasp.kinematics.quantities.batch_quantities`
    (Pinocchio's kinematics, every candidate height): within 1e-5 mm at valid poses,
    and its fit radius never above the reference's (a lower bound, docs/geometry.md
    section 3).

Plus the overflow rule: a Function with fewer crossing slots than a pose's envelope has
label changes flags the pose (``None``), never returns a wrong ``S_axis``.
"""

from __future__ import annotations

import numpy as np
import pytest

from cagegrasp.design.hand import load_design
from cagegrasp.kinematics.parametric import design_vector
from cagegrasp.kinematics.quantities import batch_quantities
from cagegrasp.optimize.evaluate import SIDE_MASK, fast_quantities
from cagegrasp.optimize.pose_function import CROSSING_SLOTS, OUTPUTS, PoseEvaluator, pose_function
from cagegrasp.units import deg_to_rad

DESIGNS = ("maeda2012", "compact_gripper")
FIELDS = ("d_tip", "L", "D", "a", "R_fit", "S_axis")


@pytest.fixture(scope="module", params=DESIGNS)
def design_and_evaluator(request):
    design = load_design(request.param)
    return design, PoseEvaluator(design)


def _poses(design, rng, n):
    """Random poses over the joint limits widened by 20 deg, foams over the bounds, strains."""
    (a1, b1), (a2, b2) = design.q1_limits, design.q2_limits
    q1 = rng.uniform(a1 - 20.0, b1 + 20.0, n)
    q2 = rng.uniform(a2 - 20.0, b2 + 20.0, n)
    f = rng.uniform(*design.foam_bounds, n)
    ms = rng.uniform(0.0, 0.9, n)
    # the region boundaries exactly: q1 = 0, q2 = 0, beta2 = q1 + q2 = 0
    q1[:6], q2[6:12] = 0.0, 0.0
    q2[12:18] = -q1[12:18]
    return q1, q2, f, ms


def _compare(ev, design, q1, q2, f, ms):
    """Largest difference per field (mm) to fast_quantities, and the overflows seen."""
    worst, over = dict.fromkeys(FIELDS, 0.0), 0
    for a, b, c, s in zip(q1, q2, f, ms):
        pq = ev(a, b, c, s)
        fq = fast_quantities(design, [a], [b], c, s)
        if pq is None:
            over += 1
            continue
        for k in FIELDS:
            worst[k] = max(worst[k], abs(getattr(pq, k) - float(getattr(fq, k)[0])))
        assert pq.applicable == bool(fq.applicable[0]), (a, b)
        assert pq.collision_free == bool(fq.collision_free[0]), (a, b)
        assert pq.cut_clear == -np.inf
    return worst, over


def test_matches_the_numpy_path_at_random_poses(design_and_evaluator):
    design, ev = design_and_evaluator
    q1, q2, f, ms = _poses(design, np.random.default_rng(11), 150)
    worst, over = _compare(ev, design, q1, q2, f, ms)
    assert over <= 2, over          # 4+ label changes: about 1 pose in 1000
    for k, v in worst.items():
        assert v <= 1e-9, (k, v)


def test_matches_the_numpy_path_at_the_table_poses(design_and_evaluator):
    from cagegrasp.optimize.select import selector

    design, ev = design_and_evaluator
    tab = selector(design, design.max_strain).tables[design.foam]
    pick = np.linspace(0, tab.c.size - 2, 12).astype(int)
    t = np.random.default_rng(5).uniform(0.0, 1.0, pick.size)   # interpolated, as an answer
    q1 = tab.q1[pick] + t * (tab.q1[pick + 1] - tab.q1[pick])
    q2 = tab.q2[pick] + t * (tab.q2[pick + 1] - tab.q2[pick])
    q1, q2 = np.concatenate([q1, tab.q1[pick]]), np.concatenate([q2, tab.q2[pick]])
    n = q1.size
    worst, over = _compare(ev, design, q1, q2, np.full(n, design.foam), np.full(n, design.max_strain))
    assert over == 0
    for k, v in worst.items():
        assert v <= 1e-9, (k, v)


def test_matches_the_reference_path(design_and_evaluator):
    design, ev = design_and_evaluator
    q1, q2, f, ms = _poses(design, np.random.default_rng(2), 60)
    ms[:] = design.max_strain
    ref = batch_quantities(design, q1, q2, f, design.max_strain)
    checked = 0
    for j in range(q1.size):
        if not (ref.applicable[j] and ref.collision_free[j]):
            continue
        pq = ev(q1[j], q2[j], f[j], ms[j])
        if pq is None:
            continue
        checked += 1
        assert pq.applicable and pq.collision_free
        for k in FIELDS:
            assert abs(getattr(pq, k) - float(getattr(ref, k)[j])) <= 1e-5, (k, q1[j], q2[j])
        assert pq.R_fit <= float(ref.R_fit[j]) + 1e-9   # every evaluated height: a lower bound
    assert checked >= 15, checked


def test_fewer_slots_than_crossings_is_flagged_not_wrong(design_and_evaluator):
    design, _ = design_and_evaluator
    fn = pose_function(design, slots=1)
    ev = PoseEvaluator(design)
    rng = np.random.default_rng(7)
    q1, q2, f, ms = _poses(design, rng, 60)
    seen = {0: 0, 1: 0}
    for a, b, c, s in zip(q1, q2, f, ms):
        fq = fast_quantities(design, [a], [b], c, s, chains=True)
        changes = len(fq.chain[0].bodies) - 1
        code = 4 * (a >= 0) + 2 * (b >= 0) + (a + b > 0)
        x = np.concatenate([[c, s, float(a + b > 0)], SIDE_MASK[code]])
        out = np.asarray(fn(deg_to_rad(np.array([a, b])), design_vector(design), x)).ravel()
        over = out[OUTPUTS.index("overflow")]
        assert over == float(changes > 1), (a, b, changes)
        if changes <= 1:
            assert abs(out[OUTPUTS.index("S_axis")] - float(fq.S_axis[0])) <= 1e-9
        seen[int(over)] += 1
        assert (ev(a, b, c, s) is None) == (changes > CROSSING_SLOTS), (a, b, changes)
    assert seen[0] >= 5 and seen[1] >= 5, seen
