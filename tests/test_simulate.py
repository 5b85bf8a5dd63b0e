"""The physics check in MuJoCo against independent answers (mm, N, s).

Every expected number comes from outside the simulation: the exact check's
escape and soft ends (a grid method), the design's dimensions, MuJoCo's
documented constraint model (rest penetration, impedance) and force balance.
Each simulation here runs in well under a second of wall time.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from cagegrasp.design.hand import load_design  # noqa: E402
from cagegrasp.kinematics.exact import exact_grasp_range  # noqa: E402
from cagegrasp.sim.mjcf import build_hand  # noqa: E402
from cagegrasp.sim.simulation import _phase, bisect_escape, caging_test, find_start, grasp_test, simulate  # noqa: E402
from cagegrasp.studies.simulation_output import write_outputs  # noqa: E402

POSE = (0.0, 30.0)


@pytest.fixture(scope="module")
def hand():
    return load_design("maeda2012")


@pytest.fixture(scope="module")
def exact(hand):
    return exact_grasp_range(hand, *POSE, tolerance=0.25)


def test_caging_escapes_below_the_exact_lower_end_and_stays_above(hand, exact):
    """0.5 mm under E the ball leaves (through the tip opening, the route at this pose); 0.5 mm over, it stays."""
    below = caging_test(hand, *POSE, exact.escape - 0.5)
    above = caging_test(hand, *POSE, exact.escape + 0.5)
    assert below.fits and below.escapes >= 1 and "tip +z" in below.escaping
    assert above.fits and above.caged and above.escapes == 0 and len(above.trials) == 8
    assert all(t.pulses >= 1 for t in above.trials)  # the random pulses were applied


def test_bisection_lands_within_the_exact_bound(hand, exact):
    b = bisect_escape(hand, *POSE, exact.escape - 1.0, exact.escape + 1.0, tolerance=0.2)
    assert b.hi - b.lo <= 0.2
    assert abs(b.radius - exact.escape) <= exact.escape_bound + b.bound + 0.5


def test_rest_penetration_is_mujocos_documented_value(hand):
    """At rest under 1 g a stiff contact sinks ``g (1 - d) timeconst^2`` (MuJoCo's docs): d = 0.99, 2 ms."""
    c = caging_test(hand, *POSE, 42.5)
    expected_mm = 9.81 * (1 - 0.99) * 0.002 ** 2 * 1e3
    assert c.rest_penetration < 0.1
    assert c.rest_penetration == pytest.approx(expected_mm, rel=0.02)
    assert c.max_penetration < 0.1  # during every push and pulse too


def test_the_model_has_the_designs_geometry(hand):
    """On the axis at z = 60 mm (beside the vertical proximal links at q1 = 0) the ball's gap to
    their soft layers is rho0 - thickness/2 - foam - R, to the cuboids rho0 - thickness/2 - R."""
    hm = build_hand(hand, *POSE, 20.0, welded=True, soft=True)
    data = mujoco.MjData(hm.model)
    hm.set_ball(data, (0.0, 0.0, 60.0))
    expected = hand.finger_base_radius - hand.half_thickness - hand.foam - 20.0
    assert hm.clearance(data, hm.soft) == pytest.approx(expected, abs=1e-6)
    expected_rigid = hand.finger_base_radius - hand.half_thickness - 20.0
    assert hm.clearance(data, hm.rigid) == pytest.approx(expected_rigid, abs=1e-6)


def _impedance(x, d0=0.9, dw=0.99, mid=0.5, p=2.0):
    """MuJoCo's solimp sigmoid at the fraction x of the width (its documentation)."""
    y = x ** p / mid ** (p - 1) if x <= mid else 1 - (1 - x) ** p / (1 - mid) ** (p - 1)
    return d0 + y * (dw - d0)


def test_foam_layer_has_the_designs_stiffness(hand):
    """A 20 mm ball pushed by 1 g onto finger 0's base layer: the force balances the weight, and
    the compression r solves ``m g = K(r) r`` with ``K(r) = K0 (d/d0)^2 (1-d0)/(1-d)``."""
    k0 = 0.8  # N/mm, not the default
    hm = build_hand(hand, *POSE, 20.0, welded=True, soft=True, foam_stiffness=k0)
    data = mujoco.MjData(hm.model)
    start, _ = find_start(hm, data, 100.0, hm.rigid + hm.soft)
    hm.set_ball(data, start)
    hm.set_ball_damping(50.0)
    hm.set_gravity((1.0, 0.0, 0.0))
    _phase(mujoco, hm, data, 3.0, start, check_escape=False)
    assert data.ncon == 1
    con = data.contact[0]
    f6 = np.zeros(6)
    mujoco.mj_contactForce(hm.model, data, 0, f6)
    weight = hm.mass * 9.81
    assert f6[0] == pytest.approx(weight, rel=1e-3)  # force balance
    width = hand.foam * hand.max_strain
    # solve m g = K(r) r for r by bisection (mm)
    lo, hi = 0.0, width
    for _ in range(60):
        r = 0.5 * (lo + hi)
        d = _impedance(r / width)
        if k0 * (d / 0.9) ** 2 * 0.1 / (1 - d) * r < weight:
            lo = r
        else:
            hi = r
    assert -con.dist * 1e3 == pytest.approx(r, rel=0.01)


def test_grasp_test_against_the_exact_ends(hand, exact):
    """R = 42.5 (the paper's softball) grasped; a ball under the soft end S floats: caged, not
    grasped; a ball over the fit end F stops the fingers short of the pose."""
    g = grasp_test(hand, *POSE, 42.5)
    assert g.status == "grasped" and g.held and g.touching and g.rest_force > 0
    assert g.max_displacement < 5.0 and g.pose_error < 1.0 and len(g.trials) == 6
    small = grasp_test(hand, *POSE, exact.soft_sup - exact.soft_bound - 2.0)
    assert small.status == "caged, not grasped" and not small.touching and small.rest_force == 0
    big = grasp_test(hand, *POSE, exact.fit + exact.fit_bound + 2.0)
    assert big.status == "pose not reached" and big.pose_error > 1.0
    # wider than the hand's opening at z = 0: rho0 - thickness/2 = 54.7 mm beside the axis
    huge = grasp_test(hand, *POSE, 80.0)
    assert huge.status == "does not fit" and not huge.fits and huge.trials == ()


def test_determinism_with_a_seed(hand):
    a = caging_test(hand, *POSE, 39.0, seed=7, trials=9)
    b = caging_test(hand, *POSE, 39.0, seed=7, trials=9)
    c = caging_test(hand, *POSE, 39.0, seed=8, trials=9)
    assert [t.final for t in a.trials] == [t.final for t in b.trials]
    assert [t.pulses for t in a.trials] == [t.pulses for t in b.trials]
    assert a.trials[-1].direction == b.trials[-1].direction != c.trials[-1].direction


def test_simulate_json_and_outputs_load_back(hand, tmp_path):
    res = simulate(hand, *POSE, 42.5, record=True)
    out = res.to_json()
    json.dumps(out, allow_nan=False)
    assert out["caged"] is True and out["grasped"] is True and out["holds"] is True
    assert out["cage"][0]["escapes"] == "0/8" and out["mujoco"] == mujoco.__version__
    assert out["sim_seconds"] > 40 and "wall_seconds" in out  # simulated time; wall time reported only
    paths = write_outputs(hand, res, tmp_path / "run")
    grasp_model = mujoco.MjModel.from_xml_path(paths["model"])
    cage_model = mujoco.MjModel.from_xml_path(paths["model_cage"])
    assert grasp_model.nu == 6 and grasp_model.nkey == 2 and cage_model.nu == 0
    # the exported model simulates like the one built here: same geoms and masses
    hm = build_hand(hand, *POSE, 42.5, welded=False, soft=True)
    assert grasp_model.ngeom == hm.model.ngeom
    assert grasp_model.body_mass[grasp_model.body("ball").id] == pytest.approx(hm.mass)
    rows = (tmp_path / "run" / "trajectory.csv").read_text().splitlines()
    assert rows[0].startswith("test,radius_mm,trial,t_s") and len(rows) > 1000
    assert (tmp_path / "run" / "displacement.png").stat().st_size > 10_000
    assert math.isfinite(float(rows[-1].split(",")[-1]))


# ----------------------------------------------------------------- the command
def _run(capsys, *argv):
    from cagegrasp.cli import main

    code = main(["simulate", *argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_softball_is_caged_and_grasped(capsys):
    code, out, _ = _run(capsys, "maeda2012", "--q1", "0", "--q2", "30", "--radius", "42.5", "--json")
    payload = json.loads(out)
    assert code == 0 and payload["caged"] is True and payload["grasped"] is True
    assert payload["cage"][0]["escapes"] == "0/8" and payload["grasp"][0]["status"] == "grasped"
    assert payload["mujoco"] == mujoco.__version__ and "wall_seconds" in payload  # reported, not timed


def test_cli_small_ball_escapes(capsys, tmp_path):
    code, out, _ = _run(capsys, "maeda2012", "--q1", "0", "--q2", "30", "--radius", "39",
                        "--test", "cage", "--out", str(tmp_path / "run"))
    assert code == 1 and "escapes 1/8 (tip +z)" in out and "NOT caged" in out
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "run" / "model.xml"))
    assert model.nu == 0 and model.nbody == 2  # welded: the world and the ball


@pytest.mark.parametrize("argv, field", [
    (["--radius", "-3"], "--radius"),
    (["--radius", "42.5", "--trials", "3"], "--trials"),
    (["--radius", "42.5", "--trials", "x"], "--trials"),
    (["--radius", "42.5", "--test", "shake"], "--test"),
    (["--radius", "42.5", "--seed", "-1"], "--seed"),
    (["--radius", "42.5", "--foam-stiffness", "0"], "--foam-stiffness"),
    (["--radius", "42.5", "--max-strain", "1.5"], "--max-strain"),
    (["--r-min", "45", "--r-max", "40"], "--r-min"),
    ([], "--radius"),
    (["--radius", "42.5", "--out", "/nonexistent/folder/run"], "--out"),
])
def test_cli_bad_input_exits_2_naming_the_field(capsys, argv, field):
    code, out, err = _run(capsys, "maeda2012", "--q1", "0", "--q2", "30", *argv)
    assert code == 2 and "Traceback" not in err
    # one error line (argparse prints its usage above) naming the flag typed
    assert err.strip().splitlines()[-1].startswith(f"cagegrasp simulate: error: {field}") or \
        f"argument {field}" in err


def test_cli_pose_outside_the_limits_exits_2(capsys):
    code, _, err = _run(capsys, "maeda2012", "--q1", "80", "--q2", "30", "--radius", "42.5")
    assert code == 2 and "q1" in err


def test_cli_without_mujoco_names_the_extra(capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco raises ImportError
    code, _, err = _run(capsys, "maeda2012", "--q1", "0", "--q2", "30", "--radius", "42.5")
    assert code == 2 and "cagegrasp[sim]" in err and "'sim' extra" in err


def test_cli_bisect_reports_the_exact_end_beside(capsys):
    code, out, _ = _run(capsys, "maeda2012", "--q1", "0", "--q2", "30", "--bisect",
                        "--tolerance", "0.25", "--json")
    payload = json.loads(out)
    assert code == 0 and payload["caged_at"] - payload["escapes_at"] <= 0.25
    assert abs(payload["difference"]) <= payload["exact_bound"] + payload["bound"] + 0.5
