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
