"""The fit sphere's maximisation (kinematics/fit.py, ``fit_radius_numeric``) on clearances
worked by hand: two knuckle discs on one side of the axis, the palm, and a rectangle far
away. Between the discs the clearance peaks midway, at ``sqrt(c^2 + (gap / 2)^2) - rho``;
above the upper disc it rises to ``h_open``, where it is ``sqrt(c^2 + (h_open - z2)^2) - rho``.
``R_fit`` is the larger of the two. The brackets of local maxima whose samples cannot
reach the best sample (the clearance is 1-Lipschitz) are skipped; the cases span both
a far lower second peak (skipped) and peaks within a sample spacing of each other,
where the second-best sample is the true maximum (refined), with the three precisions
the library uses.
"""

import math

import numpy as np
import pytest

from cagegrasp.kinematics.fit import fit_radius_numeric
from cagegrasp.kinematics.geometry import Disc, Rect

C, RHO, Z1 = 5.0, 4.0, 30.0
FAR = Rect(1000.0, 50.0, 0.0, 1.0, 1.0, 0.0, 10.0, 1.0)   # a rectangle 990 mm off the axis
#: the three precisions (reference, fast evaluator, grid) and each one's bound at a kink:
#: half its last spacing, ``h_open / (samples - 1) * (2 / (points - 1))^levels / 2``
#: (the clearance is 1-Lipschitz; the midway peak is a kink)
PRECISIONS = [({}, 1e-9), ({"samples": 129, "refine": 2, "points": 17, "levels": 6}, 1.6e-6),
              ({"samples": 33, "refine": 2, "points": 9, "levels": 4}, 6.2e-3)]


def by_hand(z2, h_open):
    mid = math.hypot(C, 0.5 * (z2 - Z1)) - RHO
    top = math.hypot(C, h_open - z2) - RHO
    return max(mid, top), (0.5 * (Z1 + z2) if mid >= top else h_open)


@pytest.mark.parametrize("kw, tol", PRECISIONS)
def test_two_peaks_by_hand(kw, tol):
    h_open = 100.0
    # z2 from a far lower midway peak (the top wins by ~10 mm) to a top peak far lower;
    # in between the two are within a sample spacing of each other
    z2 = np.concatenate([np.linspace(60.0, 72.0, 7), np.linspace(73.5, 75.5, 41), [80.0, 85.0]])
    n = z2.size
    knuckles = (Disc(np.full(n, C), np.full(n, Z1), RHO), Disc(np.full(n, C), z2, RHO))
    R, z = fit_radius_numeric(np.full(n, h_open), (FAR, FAR, FAR), knuckles, **kw)
    want = np.array([by_hand(v, h_open) for v in z2])
    assert np.all(R <= want[:, 0] + 1e-12)           # every value is an evaluated height's
    assert np.max(want[:, 0] - R) <= tol
    close = np.abs(want[:, 0] - R) <= tol
    assert np.all(np.abs(z - want[:, 1])[close] <= 1.0)   # at the right peak
    # both regimes occur: the winning peak changes sides inside the range
    assert np.any(want[:, 1] == h_open) and np.any(want[:, 1] < h_open)
