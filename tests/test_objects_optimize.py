"""optimize and select_pose with objects of any shape (docs/objects.md section 4)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cagegrasp.cli import main
from cagegrasp.design.hand import load_design
from cagegrasp.exceptions import InvalidParameterError
from cagegrasp.kinematics.placement import Placement, fit
from cagegrasp.kinematics.quantities import check_pose
from cagegrasp.optimize import optimize, select_pose
from cagegrasp.optimize.objects import prepare_object

DESIGN = load_design("maeda2012")


def test_select_pose_with_an_object():
    """The answer's sphere margins agree with the reference check at its pose, its radius is the
    closed form of the ellipsoid (44 mm), and its placement is clear by a fresh fit."""
    obj, ins = prepare_object("ellipsoid:60,45,44")
    res = select_pose(DESIGN, object=obj, exact=True)    # (no pose table to build in a test)
    assert res.result.r_min == res.result.r_max == 44.0
    chk = check_pose(DESIGN, res.q1, res.q2, radius=44.0, foam=res.foam)
    assert chk.margin == pytest.approx(res.result.margin, abs=1e-6)
    if res.feasible:
        pl = res.placement
        assert isinstance(pl, Placement)
        assert fit(DESIGN, obj, pl.T_hand_object, res.q1, res.q2, res.foam).clearance > 0
        assert chk.holds
    else:
        assert res.limiting


def test_optimize_several_objects_range():
    """Two objects: the range of their certain radii (the can's 40 mm by hand: min(R, H/2)), and a
    placement for each, or an answer that names what blocks."""
    res = optimize(DESIGN, object=["can", "dumbbell"], certify=False)
    assert res.result.r_min == pytest.approx(40.0)
    dumb = res.inscribed[1].best
    assert res.result.r_max == pytest.approx(dumb.radius - dumb.bound)
    if res.feasible:
        assert all(isinstance(p, Placement) and p.clearance > 0 for p in res.placements)
        for obj, p in zip(res.objects, res.placements):
            assert fit(DESIGN, obj, p.T_hand_object, res.q1, res.q2, res.foam).clearance > 0
    else:
        assert res.limiting
    j = res.to_json()
    assert len(j["objects"]) == 2 and set(j["objects"][0]) >= {"object", "placement"}


def test_object_and_radius_are_exclusive():
    with pytest.raises(InvalidParameterError, match="not both"):
        optimize(DESIGN, radius=40.0, object="can")
    with pytest.raises(InvalidParameterError, match="not both"):
        select_pose(DESIGN, radius=40.0, object="can")


def test_optimize_object_cli_json(capsys):
    code = main(["optimize", "maeda2012", "--object", "can", "--no-certify", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == (0 if out["feasible"] else 1)
    assert set(out["object"]) == {"name", "shape", "inscribed"}
    assert out["object"]["shape"] == "cylinder:42,80"
    if out["placement"] is not None:
        pl = out["placement"]
        T, Ti = np.array(pl["T_hand_object"]), np.array(pl["T_object_palm"])
        assert np.allclose(T @ Ti, np.eye(4), atol=1e-9)
        assert len(pl["quaternion_wxyz"]) == 4 and len(pl["position"]) == 3
        assert pl["clearance"] > 0
    else:
        assert out["placement_limiting"]
    assert main(["optimize", "maeda2012", "--object", "can", "--radius", "40"]) == 2
    assert main(["optimize", "maeda2012", "--object", "box:1,2"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err


def _answer(res) -> tuple:
    """Everything select_pose(object=) says but its wall time (bit-identical floats)."""
    pl = res.placement
    return (res.q1, res.q2, res.foam, res.status, res.feasible, res.limiting,
            None if not isinstance(pl, Placement) else
            (pl.T_hand_object.tobytes(), pl.fit_clearance, pl.closing_clearance, pl.nearest))


def test_select_pose_object_is_a_function_of_its_input():
    """The same answer searched cold, after select.prepare(design, object=obj) and from 4 threads at once;
    a cached placement that no longer clears (a corrupted cache) is never returned: the re-check
    at the pose fails and the search runs again, and a fresh fit confirms the answer."""
    import dataclasses
    import threading

    from cagegrasp.optimize import objects as mod

    obj, _ = prepare_object("can")
    mod.clear_placements()
    cold = _answer(select_pose(DESIGN, object=obj, exact=True))
    mod.clear_placements()
    from cagegrasp.optimize.select import prepare
    prepare(DESIGN, object=obj)
    assert _answer(select_pose(DESIGN, object=obj, exact=True)) == cold
    out, errors = [], []

    def run():
        try:
            for _ in range(2):
                out.append(_answer(select_pose(DESIGN, object=obj, exact=True)))
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)
    threads = [threading.Thread(target=run) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and len(out) == 8 and all(a == cold for a in out)
    res = select_pose(DESIGN, object=obj, exact=True)
    pl = res.placement
    assert isinstance(pl, Placement)
    bad = pl.T_hand_object.copy()
    bad[2, 3] -= 60.0                                       # into the palm
    replaced = 0
    with mod._LOCK:
        for key, (o, p) in list(mod._PLACEMENTS.items()):
            if o is obj and isinstance(p, Placement) and p.pose == pl.pose:
                mod._PLACEMENTS[key] = (o, dataclasses.replace(p, T_hand_object=bad))
                replaced += 1
    assert replaced == 1
    assert fit(DESIGN, obj, bad, *pl.pose, res.foam).clearance < 0
    again = select_pose(DESIGN, object=obj, exact=True)
    assert _answer(again) == cold
    assert fit(DESIGN, obj, again.placement.T_hand_object, again.q1, again.q2,
               again.foam).clearance > 0
