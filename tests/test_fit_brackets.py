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


@pytest.mark.parametrize("kw, tol", PRECISIONS)
def test_first_brackets_alone_equal_the_general_refinement(kw, tol, monkeypatch):
    """A call whose second brackets are all skipped refines the first ones on the poses'
    own parts (one clearance built: the samples'); within a batch where some pose keeps a
    second bracket the live brackets' parts are gathered (a second one). Each pose's
    numbers must be the same both ways, bit for bit, and near the hand-worked maximum."""
    from cagegrasp.kinematics import fit

    calls = []
    real = fit._clearance
    monkeypatch.setattr(fit, "_clearance", lambda *a: calls.append(1) or real(*a))
    h_open = 100.0
    z2 = np.array([60.0, 76.5, 76.7, 76.9, 85.0, 62.0])   # the two peaks tie near 76.67
    n = z2.size
    knuckles = (Disc(np.full(n, C), np.full(n, Z1), RHO), Disc(np.full(n, C), z2, RHO))
    R, z = fit_radius_numeric(np.full(n, h_open), (FAR, FAR, FAR), knuckles, **kw)
    assert len(calls) == 2   # the batch keeps a second bracket: its parts gathered
    alone_first = first_only = 0
    for j in range(n):
        calls.clear()
        kn = (Disc(np.full(1, C), np.full(1, Z1), RHO), Disc(np.full(1, C), z2[j:j + 1], RHO))
        r1, z1 = fit_radius_numeric(np.full(1, h_open), (FAR, FAR, FAR), kn, **kw)
        first_only += len(calls) == 1
        assert r1.tobytes() == R[j:j + 1].tobytes() and z1.tobytes() == z[j:j + 1].tobytes()
        want, _ = by_hand(z2[j], h_open)
        assert want - tol <= r1[0] <= want + 1e-12
        alone_first += abs(math.hypot(C, 0.5 * (z2[j] - Z1)) - math.hypot(C, h_open - z2[j])) > 3.0
    assert first_only >= alone_first >= 3   # far apart peaks: these alone skip their second bracket
