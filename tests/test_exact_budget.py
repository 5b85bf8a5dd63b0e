"""The exact check's resource budget: estimates before allocating, refusals that name what fits."""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest

from cagegrasp.design.hand import load_design
from cagegrasp.design.planar import DiscSystem
from cagegrasp.exceptions import InvalidParameterError, ResourceLimitError
from cagegrasp.kinematics.exact import exact_grasp_range, exact_grasp_range_2d
from cagegrasp.kinematics.exact.budget import GIB, Budget, _round_up
from cagegrasp.kinematics.exact.core import _box_nodes, _fit_budget

SMALL = dict(max_memory=0.5 * GIB, max_seconds=5.0)  #: a small budget: refusals at cheap tolerances


@pytest.fixture(scope="module")
def maeda():
    return load_design("maeda2012")


def test_box_nodes_by_hand():
    # a box of 7 x 4 x 19 coarse cells at subdivision 22: (7*22+1)(4*22+1)(19*22+1) = 155 * 89 * 419
    assert _box_nodes([np.array([7, 4, 19])], 22) == 155 * 89 * 419
    assert _box_nodes([(2, 3), (1, 1)], 10) == 21 * 31 + 11 * 11


def test_fit_budget_lowers_large_subdivisions_in_few_steps():
    boxes = [(np.array([0, 0]), np.array([40, 50]), 16000), (np.array([0, 60]), np.array([3, 63]), 5)]
    out = _fit_budget(boxes, 1_000_000)
    assert sum(int(np.prod((hi - lo) * k + 1)) for lo, hi, k in out) <= 1_000_000
    assert out[1][2] == 5 and out[0][2] >= 10  # the large one lowered, not to 1


def test_round_up():
    assert _round_up(0.0701) == pytest.approx(0.071) and _round_up(18.01) == pytest.approx(19.0)
    assert _round_up(0.07) == pytest.approx(0.07)


def test_tolerance_of_the_issue_is_refused_before_allocating(maeda):
    """0.01 mm at maeda2012 needs hundreds of GiB: refused at the estimate, within megabytes."""
    tracemalloc.start()
    with pytest.raises(ResourceLimitError) as err:
        exact_grasp_range(maeda, 0.0, 30.0, tolerance=0.01)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    e = err.value
    assert e.field == "tolerance" and e.value == 0.01
    assert e.needed_bytes > 10 * GIB and e.max_bytes == 2 * GIB and e.max_seconds == 60.0
    assert 0.01 < e.smallest < 0.25  # 0.25 mm is known to fit (the default)
    assert "0.01" in str(e) and f"{e.smallest:.2g}" in str(e)
    assert peak < 0.3 * GIB


def test_the_suggested_tolerance_fits(maeda):
    with pytest.raises(ResourceLimitError) as err:
        exact_grasp_range(maeda, 0.0, 30.0, tolerance=0.1, **SMALL)
    t = err.value.smallest
    assert 0.1 < t <= 0.3
    tracemalloc.start()
    res = exact_grasp_range(maeda, 0.0, 30.0, tolerance=t, **SMALL)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak <= SMALL["max_memory"]  # measured, not the estimate
    assert res.info["estimated_bytes"] <= SMALL["max_memory"]
    # the figures that decide the range meet the tolerance; the default run agrees within bounds
    ref = exact_grasp_range(maeda, 0.0, 30.0, tolerance=0.25)
    assert res.escape_bound <= t and res.fit_bound <= t
    assert abs(res.escape - ref.escape) <= res.escape_bound + ref.escape_bound
    assert abs(res.fit - ref.fit) <= res.fit_bound + ref.fit_bound


def test_the_planar_case_of_the_issue():
    """Point robots 1 km apart: refused at 0.1 mm; at the suggestion, E = d/2 - r and F = d/sqrt(3) - r."""
    system = DiscSystem(1e-6, 1e-6, 1e6, 1e6, 1e6)
    with pytest.raises(ResourceLimitError) as err:
        exact_grasp_range_2d(system, 0.1)
    t = err.value.smallest
    assert 0.1 < t < 1000.0
    with pytest.raises(ResourceLimitError) as err:
        exact_grasp_range_2d(system, 0.1, **SMALL)
    t_small = err.value.smallest
    assert t_small >= t  # a smaller budget needs a coarser tolerance
    res = exact_grasp_range_2d(system, t_small, **SMALL)
    # the escape is through the middle of a side, the fit end is the circumcentre's clearance
    assert abs(res.escape - (0.5e6 - 1e-6)) <= res.escape_bound
    assert abs(res.fit - (1e6 / math.sqrt(3.0) - 1e-6)) <= res.fit_bound


def test_full_method_is_refused_by_its_grid_size(maeda):
    with pytest.raises(ResourceLimitError) as err:
        exact_grasp_range(maeda, 0.0, 30.0, tolerance=0.02, method="full")
    # the full grid at the fine spacing: (size / h)^3 nodes; the suggestion scales as nodes^(1/3)
    assert err.value.smallest > 0.02


@pytest.mark.parametrize("tol, fragment", [(1e308, "at most 1e+06"), (20.0, "a tenth"),
                                           (math.nan, "finite"), (0.001, "at least 0.01")])
def test_tolerance_bounds(maeda, tol, fragment):
    with pytest.raises(InvalidParameterError) as err:
        exact_grasp_range(maeda, 0.0, 30.0, tolerance=tol)
    assert err.value.field == "tolerance" and fragment in str(err.value)


@pytest.mark.parametrize("kw, field", [
    (dict(max_memory=math.nan), "max_memory"), (dict(max_memory=1e308), "max_memory"),
    (dict(max_memory=True), "max_memory"), (dict(max_memory=0.1 * GIB), "max_memory"),
    (dict(max_seconds="60"), "max_seconds"), (dict(max_seconds=0.0), "max_seconds"),
    (dict(max_seconds=math.inf), "max_seconds"),
])
def test_budget_arguments_are_validated(maeda, kw, field):
    with pytest.raises(InvalidParameterError) as err:
        exact_grasp_range(maeda, 0.0, 30.0, **kw)
    assert err.value.field == field


def test_budget_defaults():
    b = Budget()
    assert b.max_bytes == 2 * GIB and b.max_seconds == 60.0
    assert b.live_nodes > 10_000_000 and b.laid_nodes > 10_000_000
