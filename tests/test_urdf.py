"""The generated URDF and its Pinocchio models (docs/geometry.md section 1)."""

import math

import pinocchio as pin
import pytest

from cagegrasp.design.hand import load_design
from cagegrasp.kinematics.hand_model import hand_model
from cagegrasp.kinematics.urdf import hand_urdf


@pytest.fixture(scope="module")
def design():
    return load_design("maeda2012")


def test_model_structure_and_limits(design):
    hm = hand_model(design)
    m = hm.model
    assert m.nq == 6 and m.njoints == 7
    for i in range(3):
        for k, lim in ((1, design.q1_limits), (2, design.q2_limits)):
            j = m.getJointId(f"f{i}_q{k}")
            iq = m.idx_qs[j]
            assert m.lowerPositionLimit[iq] == pytest.approx(math.radians(lim[0]), abs=1e-12)
            assert m.upperPositionLimit[iq] == pytest.approx(math.radians(lim[1]), abs=1e-12)
    kinds = sorted(type(o.geometry).__name__ for o in hm.geom_model.geometryObjects)
    # 9 boxes, 9 soft cylinders, 6 knuckles, the palm
    assert kinds.count("Box") == 9 and kinds.count("Cylinder") == 16


def test_positive_angle_closes_the_hand(design):
    """Fingertip frames in metres: at q = 0 the tip is straight above the base
    (rho0, l0 + l1 + l2); a positive q1 moves it towards the axis."""
    hm = hand_model(design)
    m = hm.model
    data = m.createData()
    tip = m.getFrameId("f0_fingertip")
    pin.framesForwardKinematics(m, data, hm.configuration(0.0, 0.0))
    p0 = data.oMf[tip].translation * 1000
    assert p0 == pytest.approx([design.finger_base_radius, 0, sum(design.link_lengths)], abs=1e-9)
    pin.framesForwardKinematics(m, data, hm.configuration(math.radians(10), 0.0))
    p1 = data.oMf[tip].translation * 1000
    l0, l1, l2 = design.link_lengths
    assert p1[0] == pytest.approx(design.finger_base_radius - (l1 + l2) * math.sin(math.radians(10)), abs=1e-9)
    assert p1[2] == pytest.approx(l0 + (l1 + l2) * math.cos(math.radians(10)), abs=1e-9)


def test_foam_sets_the_soft_cylinders(design):
    urdf = hand_urdf(design, foam=12.0)
    m = pin.buildModelFromXML(urdf)
    g = pin.buildGeomFromUrdfString(m, urdf, pin.GeometryType.COLLISION)
    radii = sorted({round(o.geometry.radius * 1000, 9) for o in g.geometryObjects
                    if type(o.geometry).__name__ == "Cylinder"})
    assert radii == [18.0, 30.0, 100.0]  # knuckles, soft parts (18 + 12), palm


def test_joint_effort_reaches_the_mujoco_servos():
    """One effort limit: the URDF's ``<limit effort="10">`` (N m) is what MuJoCo reads and what
    the grasp test's position servos may exert; the servos follow the joints by role, not name."""
    pytest.importorskip("mujoco")
    from cagegrasp.sim.mjcf import build_hand

    design = load_design("maeda2012")
    assert 'effort="10"' in hand_urdf(design)
    hm = build_hand(design, 0.0, 30.0, 42.5, welded=False, start=(0.0, 0.0, 60.0))
    m = hm.model
    assert m.nu == 6
    for a in range(m.nu):
        assert list(m.actuator_forcerange[a]) == [-10.0, 10.0]
        assert m.actuator(a).name == m.joint(int(m.actuator_trnid[a, 0])).name
    assert [m.joint(j).name for j in range(m.njnt) if m.joint(j).name != "ball"] == [
        f"f{i}_q{k}" for i in range(3) for k in (1, 2)]
