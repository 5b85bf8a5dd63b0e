"""The simulation harness on Section III: the analytic escape radius of three disc robots.

A disc object passes between robots i and j iff ``2 R < d_ij - 2 r_rigid``, so
it escapes iff ``R < max d_ij / 2 - r_rigid`` (computed by hand below). The
harness must find that answer to 0.5 mm.
"""

from __future__ import annotations

import pytest

pytest.importorskip("mujoco")

from cagegrasp.design.planar import DiscSystem, equilateral  # noqa: E402
from cagegrasp.sim.simulation2d import planar_caging_test  # noqa: E402


@pytest.mark.parametrize("system, threshold, widest", [
    (equilateral(168.0, 198.0, 600.0), 600.0 / 2 - 168.0, None),  # the paper's robots: 132 mm
    (DiscSystem(50.0, 50.0, 300.0, 260.0, 220.0), 300.0 / 2 - 50.0, "gap 1-2"),  # 100 mm
], ids=["section-III", "scalene"])
def test_escapes_below_the_gap_and_stays_above(system, threshold, widest):
    below = planar_caging_test(system, threshold - 0.5)
    above = planar_caging_test(system, threshold + 0.5)
    assert below.fits and below.escapes >= 1
    assert above.fits and above.caged
    if widest:  # only the widest gap lets it out when pushed straight at a gap
        gaps = [t for t in below.trials if t.label.startswith("gap")]
        assert [t.label for t in gaps if t.escaped] == [widest]
    else:
        assert all(t.escaped for t in below.trials if t.label.startswith("gap"))
    assert above.max_penetration < 0.5  # impacts sink the stiff contacts by less than the margin


def test_a_disc_too_big_for_the_cage_has_no_start():
    """The centroid of the paper's triangle is 600/sqrt(3) mm from each robot: R > 346.4 - 168 does not fit."""
    c = planar_caging_test(equilateral(168.0, 168.0, 600.0), 600.0 / 3 ** 0.5 - 168.0 + 1.0)
    assert not c.fits and not c.caged and c.escapes is None
