"""The foam never passes through the palm at a pose the optimiser returns (docs/geometry.md section 10).

The check is :func:`cagegrasp.kinematics.pose_checks.palm_low` (reference and fast
path) and the NLP's palm rows on the soft rectangles' corners. A design with a
short base link (20 mm) and thick foam (40 mm) makes it bind: closing the hand
(larger q1) lowers the bottom cap of link 1's soft cylinder to
``l0 - (t/2 + foam) sin q1``, which reaches the palm at ``q1 = asin(20 / 58)``
= 20.171 deg, worked by hand.
"""

from __future__ import annotations

import math

import pytest

from cagegrasp.design.hand import load_design
from cagegrasp.kinematics.quantities import check_pose
from cagegrasp.optimize.optimizer import optimize


@pytest.mark.parametrize("radius", [25.0, 28.0])
def test_optimum_keeps_the_foam_above_the_palm(radius):
    d = load_design("maeda2012").replace(link_lengths=(20.0, 45.0, 35.0))
    res = optimize(d, radius=radius, foam=40.0, condition="paper", certify=False)
    q1_max = math.degrees(math.asin(20.0 / (d.half_thickness + 40.0)))
    assert q1_max == pytest.approx(20.171, abs=1e-3)
    assert abs(res.q1) <= q1_max + 1e-6
    low = 20.0 - (d.half_thickness + res.foam) * math.sin(math.radians(abs(res.q1)))
    assert low >= -1e-6
    check_pose(d, res.q1, res.q2, radius=radius, foam=res.foam)  # the reference accepts the pose
