"""The coarse grid's on-axis certificate (optimize/evaluate.py ``GRID_CHAIN_SAMPLES``)
against a dense sampling.

The grid reads the on-axis envelope on fewer heights than the other paths; its
``S_axis`` must still be an upper bound of the on-axis clearance (so the grid's soft
margins are lower bounds, which the capped search needs): at every valid cell of both
bundled designs it is at least the largest clearance on a dense sampling of the axis
(2049 heights), itself a lower bound of the maximum. (The restart of a solve at the
iteration limit is tested by tests/test_lexicographic_stages.py, maeda2012 at 42.9 mm.)
"""

from __future__ import annotations

import numpy as np
import pytest

from cagegrasp.design.hand import load_design
from cagegrasp.kinematics.backend import NP
from cagegrasp.kinematics.soft_sound import axis_distances
from cagegrasp.optimize.global_search import grid_table
from cagegrasp.optimize.pieces import numeric_parts

DENSE = 2049      #: heights of the dense on-axis sampling
BOUND_TOL = 1e-9  #: mm: the certificate may be below the sampled clearance by rounding only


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
