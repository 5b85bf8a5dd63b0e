"""batch_quantities evaluates a large array of poses in blocks (kinematics/quantities.py).

No figure of a pose depends on another pose, so every field of a large batch,
cut into blocks of ``POSE_BLOCK``, must equal the same pose evaluated alone (a
batch of one, a single block): the test catches a block misplaced or dropped at
a boundary, a field left out of the concatenation and a lost shape.
"""

import dataclasses

import numpy as np

from cagegrasp.design.hand import load_design
from cagegrasp.kinematics.quantities import POSE_BLOCK, BatchQuantities, batch_quantities
from cagegrasp.kinematics.soft_sound import Cut


def test_blocks_equal_each_pose_alone():
    d = load_design("compact_gripper")
    rng = np.random.default_rng(7)
    shape = (3, 2 * POSE_BLOCK // 3 + 5)  # more than two blocks, not a multiple of one
    (lo1, hi1), (lo2, hi2) = d.q1_limits, d.q2_limits
    q1 = rng.uniform(lo1 - 5.0, hi1 + 5.0, shape)  # some outside the limits: evaluated all the same
    q2 = rng.uniform(lo2 - 5.0, hi2 + 5.0, shape)
    foam = rng.uniform(*d.foam_bounds, shape)
    cuts = (Cut((0.0, 0.0, 30.0), 0, (0.0, 0.0, 30.0)),)
    b = batch_quantities(d, q1, q2, foam, 0.6, cuts)
    names = [f.name for f in dataclasses.fields(BatchQuantities)]
    assert q1.size > 2 * POSE_BLOCK
    for n in names:
        assert getattr(b, n).shape == shape, n
    for k in rng.choice(q1.size, 40, replace=False).tolist() + [0, POSE_BLOCK - 1, POSE_BLOCK, q1.size - 1]:
        i = np.unravel_index(k, shape)
        one = batch_quantities(d, q1[i], q2[i], foam[i], 0.6, cuts)
        for n in names:
            assert np.array_equal(getattr(b, n)[i], getattr(one, n), equal_nan=True), (n, k)


def test_known_openings_reuse_the_reference_bit_for_bit(monkeypatch):
    """Inside ``known_openings`` the opening of a pose that ``batch_quantities`` evaluated
    is reused: ``pose_opening`` returns the numbers it computes outside the scope (and
    raises the same collision error), without evaluating the pose again; outside a scope,
    and in a new scope, nothing is kept."""
    import pytest

    from cagegrasp.exceptions import CollisionError
    from cagegrasp.kinematics import quantities as Q

    d = load_design("maeda2012")
    rng = np.random.default_rng(12)
    q1, q2 = rng.uniform(*d.q1_limits, 30), rng.uniform(*d.q2_limits, 30)
    foam = rng.uniform(*d.foam_bounds, 30)
    free = batch_quantities(d, q1, q2, foam).collision_free
    assert free.any() and not free.all()  # both kinds of pose occur

    def opening(j):
        try:
            return Q.pose_opening(d, float(q1[j]), float(q2[j]), float(foam[j]))
        except CollisionError as e:
            return str(e)

    plain = [opening(j) for j in range(30)]
    calls = []
    real = Q._section3
    monkeypatch.setattr(Q, "_section3", lambda *a: calls.append(1) or real(*a))
    with Q.known_openings():
        batch_quantities(d, q1, q2, foam)
        n = len(calls)
        assert [opening(j) for j in range(30)] == plain
        assert len(calls) == n       # every opening was the batch's
    with Q.known_openings():         # a new scope knows nothing
        assert opening(0) == plain[0] and len(calls) == n + 1
    assert opening(1) == plain[1] and len(calls) == n + 2   # outside a scope: computed
    with pytest.raises(CollisionError):
        with Q.known_openings():
            batch_quantities(d, q1, q2, foam)
            j = int(np.flatnonzero(~free)[0])
            Q.pose_opening(d, float(q1[j]), float(q2[j]), float(foam[j]))
