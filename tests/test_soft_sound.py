"""The sound soft condition (docs/geometry.md section 4) and certified optima (section 5).

Independent references: a brute force of the on-axis clearance over 10^4 heights
with the exact check's own signed-distance fields (kinematics/exact/distance.py,
built from the Pinocchio geometry model, not from the flexion-plane rectangles);
a pose worked by hand; the exact check itself for the counterexamples to (24);
and the exact check re-run at another tolerance for the property test.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from test_exact import COUNTEREXAMPLES, _random_design

from cagegrasp.cli import main
from cagegrasp.design.hand import load_design
from cagegrasp.kinematics.backend import NP
from cagegrasp.kinematics.exact import exact_grasp_range, hand_bodies
from cagegrasp.kinematics.fit import fit_radius_numeric
from cagegrasp.kinematics.hand_model import hand_model
from cagegrasp.kinematics.quantities import batch_quantities, check_pose, pose_quantities
from cagegrasp.kinematics.soft_sound import (
    BODIES_3D,
    body_distances_3d,
    cut_distances,
    nearest_cut,
    to_finger_frame,
)
from cagegrasp.optimize.optimizer import optimize, optimize_request
from cagegrasp.optimize.problem import make_request

DEG = math.pi / 180.0
COMPACT_CASE = dict(q1=-2.447, q2=61.243, foam=3.68)   # the paper condition's refuted answer


def _soft_parts(design, q1, q2, foam):
    parts = hand_model(design).parts(np.array([q1 * DEG]), np.array([q2 * DEG]))
    return parts, parts.soft(design.half_thickness + foam)


@pytest.mark.parametrize("name, q1, q2, foam", [
    ("compact_gripper", -2.447, 61.243, 3.68), ("maeda2012", 0.0, 30.0, 27.0),
    ("maeda2012", -15.0, 40.0, 12.0), ("compact_gripper", 10.0, 20.0, 0.0),
    ("maeda2012", -18.0, 41.0, 6.4)])
def test_axis_clearance_against_a_brute_force_of_the_exact_fields(name, q1, q2, foam):
    """S_axis (the chain certificate) against 10^4 heights of the exact check's soft field."""
    d = load_design(name)
    b = batch_quantities(d, q1, q2, foam)
    h_open = float(b.h_open)
    z = np.linspace(0.0, h_open, 10_001)
    field = hand_bodies(d, q1, q2, foam).soft          # rigid + soft bodies + palm, 3-D
    brute = float(np.max(field.at_points(np.stack([0 * z, 0 * z, z], axis=1))))
    cert = float(b.S_axis)
    # the certificate is an upper bound; the brute force misses at most half a step (1-Lipschitz)
    assert brute - 1e-9 <= cert <= brute + 0.5 * h_open / 10_000 + 1e-9
    parts, soft = _soft_parts(d, q1, q2, foam)
    lower, _ = fit_radius_numeric(b.h_open, soft, parts.knuckles)  # a sampled lower bound of S_axis
    assert float(lower) == pytest.approx(cert, abs=1e-8)   # a second method: sampled maximiser


def test_axis_clearance_worked_by_hand():
    """maeda2012 at q1 = 0, q2 = 30 deg, foam 27 mm: the base and proximal links are
    vertical, their soft parts' inner faces at r = rho0 - t/2 - foam = 72.746 - 18 - 27;
    the palm meets that clearance at z = 27.746, it stays so along both vertical links,
    and the inclined distal soft part only comes closer: S_axis = 27.746 mm, reached on a
    plateau from z = 27.746 mm up."""
    d = load_design("maeda2012")
    q = pose_quantities(d, 0.0, 30.0)
    assert q.S_axis == pytest.approx(72.746 - 18.0 - 27.0, abs=1e-8)
    assert 27.746 - 1e-6 <= q.z_soft <= q.h_open
    m = check_pose(d, 0.0, 30.0, radius=42.5).margins
    assert m["soft_sound"] == pytest.approx(42.5 - 27.746, abs=1e-8)


@pytest.mark.parametrize("base, changes, q1, q2, radius", COUNTEREXAMPLES)
def test_counterexamples_to_24_fail_the_sound_condition(base, changes, q1, q2, radius):
    """(25) holds there but the exact check refutes the grasp; soft_sound says no (within
    the exact check's bound of its soft end)."""
    d = load_design(base).replace(name="counterexample", **changes)
    paper = check_pose(d, q1, q2, radius=radius, condition="paper")
    sound = check_pose(d, q1, q2, radius=radius)
    assert paper.holds and not sound.holds and sound.limiting == "soft_sound"
    ex = exact_grasp_range(d, q1, q2, tolerance=0.25)
    assert sound.margins["soft_sound"] <= 0.0
    assert abs(sound.quantities.S_axis - ex.soft_sup) <= ex.soft_bound


def test_body_distances_3d_against_the_exact_fields():
    """The cut rows' 3-D distances (flexion-plane parts, three fingers by rotation) against
    the exact check's fields on 400 seeded points of the cage."""
    d = load_design("compact_gripper")
    q1, q2, foam = -2.447, 61.243, 3.68
    parts, soft = _soft_parts(d, q1, q2, foam)
    field = hand_bodies(d, q1, q2, foam).soft
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(-30, 30, 400), rng.uniform(-30, 30, 400), rng.uniform(1, 60, 400)])
    ours = []
    for p in pts:
        best = math.inf
        for i in range(3):
            x, y, z = to_finger_frame(p, i)
            ds = body_distances_3d(x, y, z, parts.rigid, soft, parts.knuckles, 0.5 * d.link_width, NP)
            best = min(best, min(float(np.ravel(v)[0]) for v in ds))
        ours.append(best)
    ref = field.at_points(pts)
    outside = ref > 0.05   # outside every body the signed distances are exact distances
    assert outside.sum() > 100
    np.testing.assert_allclose(np.array(ours)[outside], ref[outside], atol=1e-6)


def test_sound_optimum_of_the_refuted_case_is_certified():
    """compact_gripper 21.99-22.99 mm: the paper condition's answer is refuted by the exact
    check; the default (sound, certified) answer holds."""
    d = load_design("compact_gripper")
    paper = optimize(d, r_min=21.99, r_max=22.99, condition="paper", certify=True)
    assert paper.certified["verdict"] == "fails" and not paper.feasible
    assert "soft_sound" in paper.advice
    sound = optimize(d, r_min=21.99, r_max=22.99)
    assert sound.condition == "sound" and sound.feasible
    assert sound.certified["verdict"] == "holds" and sound.margins["soft_sound"] > 0
    lo, hi = sound.certified["grasp_range"]
    b = sound.certified["bound"]
    assert lo + b < 21.99 and 22.99 <= hi - b


def test_a_cut_row_moves_the_pocket():
    """The cut mechanism end to end: the exact check's witness at the refuted pose becomes a
    row; the optimum with it keeps the witness's clearance below R_min - m (checked on the
    reference parts), and the exact check certifies that optimum."""
    d = load_design("compact_gripper")
    c = COMPACT_CASE
    ex = exact_grasp_range(d, c["q1"], c["q2"], c["foam"], tolerance=0.25)
    witness = ex.info["soft_witness"]
    parts, soft = _soft_parts(d, c["q1"], c["q2"], c["foam"])
    cut, dist = nearest_cut(witness, parts.rigid, soft, parts.knuckles, 0.5 * d.link_width)
    assert dist == pytest.approx(ex.soft_sup, abs=ex.soft_bound + 1e-6)  # the witness is the pocket
    assert BODIES_3D[cut.body] in BODIES_3D
    req = dataclasses.replace(make_request(d, r_min=21.99, r_max=22.99), cuts=(cut,))
    res = optimize_request(req)
    parts2, soft2 = _soft_parts(d, res.q1, res.q2, res.foam)
    clear = float(cut_distances([cut], parts2.rigid, soft2, parts2.knuckles, 0.5 * d.link_width)[0, 0])
    assert clear <= 21.99 - res.margin + 1e-5
    assert res.margins["soft_sound"] <= 21.99 - clear + 1e-9
    ex2 = exact_grasp_range(d, res.q1, res.q2, res.foam, tolerance=0.25)
    assert ex2.verdict(21.99, 22.99) == "holds"


def test_paper_condition_reproduces_todays_optimum():
    """The paper condition's optimum at maeda2012 40-45 mm, as the README has always shown it."""
    res = optimize(load_design("maeda2012"), r_min=40, r_max=45, condition="paper", certify=False)
    assert (res.q1, res.q2, res.foam) == pytest.approx((0.0, 50.534, 20.41), abs=2e-3)
    assert res.margin == pytest.approx(1.5886, abs=1e-4) and res.limiting == "side"


def test_property_feasible_is_never_refuted():
    """Seeded: 30 random designs around both bundled designs and random object ranges.
    Whenever optimize (default: sound condition, certified at 0.5 mm) says feasible, an
    independent exact check at 0.2 mm does not say 'fails'. (Nearly every seeded case is
    feasible, so 30 cases check the claim at 20 or more answers; the 500-case run is
    tests/benchmarks/bench_soundness.py.)"""
    rng = np.random.default_rng(91)
    bases = [load_design("maeda2012"), load_design("compact_gripper")]
    feasible = refuted = 0
    for k in range(30):
        d = _random_design(rng, bases[k % 2])
        size = d.finger_base_radius * 0.6
        l_base = math.sqrt(3.0) * (d.finger_base_radius - d.half_thickness) - 0.5 * d.link_width
        lo = 0.5 * l_base + float(rng.uniform(0.2, 0.12 * size))   # above the side cap
        hi = lo + float(rng.uniform(0.0, 0.08 * size))
        try:
            res = optimize(d, r_min=lo, r_max=hi, tie_break=False, tolerance=0.5)
        except Exception as exc:  # noqa: BLE001  (a solver failure is not a feasible answer)
            assert "converge" in str(exc) or "solver" in str(exc).lower()
            continue
        if res.feasible:
            feasible += 1
            ex = exact_grasp_range(d, res.q1, res.q2, res.foam, tolerance=0.2)
            refuted += ex.verdict(lo, hi) == "fails"
    assert feasible >= 20        # the test exercises the claim
    assert refuted == 0


def test_cli_default_certifies_and_reports_both_soft_margins(capsys):
    import json

    code = main(["optimize", "compact_gripper", "--r-min", "21.99", "--r-max", "22.99", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["feasible"] and out["condition"] == "sound"
    assert {"soft", "soft_sound"} <= set(out["margins"]) and out["certified"]["verdict"] == "holds"
    code = main(["optimize", "compact_gripper", "--r-min", "21.99", "--r-max", "22.99",
                 "--condition", "paper", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 1 and not out["feasible"] and out["certified"]["verdict"] == "fails"
    code = main(["optimize", "maeda2012", "--radius", "42.5", "--no-certify", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and "certified" not in out
    assert main(["optimize", "maeda2012", "--radius", "42.5", "--condition", "nope"]) == 2


def test_decision_table_when_the_exact_check_cannot_decide(monkeypatch, capsys):
    """docs/geometry.md 5.1: a positive sound margin whose exact verdict stays 'undecided'
    (here an escape end within its bound of R_min at every tolerance) is not feasible,
    keeps status 'optimal', is re-checked once at the 0.1 mm floor, and exits 1 with advice
    naming the certified radii. The exact result is a stand-in: the table's logic, not the
    check's numbers, is under test."""
    import cagegrasp.optimize.certify as cert
    from cagegrasp.kinematics.exact import ExactResult

    tolerances = []

    def undecided(design, q1, q2, foam, max_strain, tolerance, **budget):  # max_memory, max_seconds
        tolerances.append(tolerance)
        e, f = 42.45, 60.0   # E within its bound (0.1) of R_min = 42.5
        return ExactResult((e, f), 20.0, (e, f), 0.1, e, 0.1, f, 0.1, 0.1, True, {})

    monkeypatch.setattr(cert, "exact_grasp_range", undecided)
    d = load_design("maeda2012")
    res = optimize(d, radius=42.5)
    assert res.margin > 0 and not res.feasible and res.status == "optimal"
    assert res.certified["verdict"] == "undecided" and res.certified["tolerance"] == 0.1
    assert tolerances == [0.25, 0.1]          # tightened once, to the documented floor
    assert res.advice.startswith("not certified") and "R_min above 42.55 mm" in res.advice
    assert main(["optimize", "maeda2012", "--radius", "42.5", "--json"]) == 1
