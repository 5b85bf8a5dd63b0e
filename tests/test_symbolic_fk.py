"""Symbolic (CasADi) forward kinematics against Pinocchio's numeric forward kinematics."""

from __future__ import annotations

import gc

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from cagegrasp.exceptions import CagegraspError, InvalidParameterError, ResourceNotFoundError
from cagegrasp.kinematics import symbolic
from cagegrasp.kinematics.symbolic import (
    frame_placements_function,
    joint_placements_function,
    load_erd_robot,
    robots_dir,
)

ROBOTS = ["finger_edu", "ur5", "panda", "allegro_right"]
N_CONFIGS = 20


@pytest.fixture(scope="module")
def models() -> dict[str, pin.Model]:
    return {name: load_erd_robot(name) for name in ROBOTS}


def _unit(rng: np.random.Generator, n: int) -> np.ndarray:
    v = rng.normal(size=n)
    return v / np.linalg.norm(v)


def random_q(model: pin.Model, rng: np.random.Generator) -> np.ndarray:
    """A configuration within the limits ([-pi, pi] where unbounded), normalised where needed."""
    q = np.zeros(model.nq)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    for jm in model.joints[1:]:
        i, nq, nv = jm.idx_q, jm.nq, jm.nv
        if nq == nv:
            a, b = lo[i : i + nq].copy(), hi[i : i + nq].copy()
            unbounded = ~np.isfinite(a) | ~np.isfinite(b) | (np.abs(a) > 1e30) | (np.abs(b) > 1e30)
            a[unbounded], b[unbounded] = -np.pi, np.pi
            q[i : i + nq] = rng.uniform(a, b)
        elif (nq, nv) == (2, 1):  # unbounded revolute: (cos, sin)
            t = rng.uniform(-np.pi, np.pi)
            q[i : i + 2] = np.cos(t), np.sin(t)
        elif (nq, nv) == (4, 3):  # spherical: unit quaternion (x, y, z, w)
            q[i : i + 4] = _unit(rng, 4)
        elif (nq, nv) == (7, 6):  # free flyer: translation + unit quaternion
            q[i : i + 7] = np.r_[rng.uniform(-1, 1, 3), _unit(rng, 4)]
        else:
            raise AssertionError(f"no sampler for {jm.shortname()}")
    return q


def assert_frames_match(model: pin.Model, f: ca.Function, q: np.ndarray, tol: float) -> None:
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    out = f(q=q)
    for name in f.name_out()[::2]:
        frame = name[2:]
        M = data.oMf[model.getFrameId(frame)]
        np.testing.assert_allclose(np.array(out[f"R_{frame}"]), M.rotation, rtol=0, atol=tol,
                                   err_msg=f"R of {frame}")
        np.testing.assert_allclose(np.array(out[f"p_{frame}"]).ravel(), M.translation, rtol=0,
                                   atol=tol, err_msg=f"p of {frame}")


def test_robots_dir_holds_the_urdfs():
    root = robots_dir()
    assert root.is_dir() and (root / "ur_description").is_dir()
    for rel in symbolic.ERD_ROBOTS.values():
        assert (root / rel).is_file(), rel


def test_robots_dir_missing_raises(monkeypatch):
    def missing(name):
        raise symbolic.importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(symbolic.importlib.metadata, "distribution", missing)
    monkeypatch.setattr(symbolic.importlib.util, "find_spec", lambda name: None)
    with pytest.raises(ResourceNotFoundError, match="example-robot-data") as err:
        robots_dir()
    assert isinstance(err.value, CagegraspError) and err.value.searched


def test_unknown_robot_raises():
    with pytest.raises(InvalidParameterError, match="ur5"):
        load_erd_robot("ur6")


@pytest.mark.parametrize("robot", ROBOTS)
def test_frame_placements_match_pinocchio(models, robot):
    model = models[robot]
    f = frame_placements_function(model)
    assert f.n_in() == 1 and f.size_in(0) == (model.nq, 1)
    assert f.n_out() == 2 * len({fr.name for fr in model.frames})
    rng = np.random.default_rng(1234)
    for _ in range(N_CONFIGS):
        assert_frames_match(model, f, random_q(model, rng), tol=1e-10)


@pytest.mark.parametrize("robot", ROBOTS)
def test_joint_placements_match_pinocchio(models, robot):
    model = models[robot]
    f = joint_placements_function(model)
    assert f.n_out() == 2 * (model.njoints - 1)
    rng = np.random.default_rng(99)
    data = model.createData()
    for _ in range(5):
        q = random_q(model, rng)
        pin.forwardKinematics(model, data, q)
        out = f(q=q)
        for i in range(1, model.njoints):
            n = model.names[i]
            np.testing.assert_allclose(np.array(out[f"R_{n}"]), data.oMi[i].rotation, atol=1e-10)
            np.testing.assert_allclose(np.array(out[f"p_{n}"]).ravel(), data.oMi[i].translation,
                                       atol=1e-10)


def _translation_jacobian(model: pin.Model, frame: str) -> ca.Function:
    q = ca.SX.sym("q", model.nq)
    p = frame_placements_function(model, [frame])(q)[1]
    return ca.Function("J", [q], [ca.jacobian(p, q)])


@pytest.mark.parametrize("robot, frame", [("ur5", "tool0"), ("panda", "panda_hand_tcp"),
                                          ("panda", "panda_leftfinger")])
def test_translation_jacobian_matches_finite_differences(models, robot, frame):
    model = models[robot]
    data, fid = model.createData(), model.getFrameId(frame)
    J = _translation_jacobian(model, frame)

    def p(q):
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[fid].translation.copy()

    rng, h = np.random.default_rng(7), 1e-6
    for _ in range(5):
        q = random_q(model, rng)
        fd = np.column_stack([(p(q + h * e) - p(q - h * e)) / (2 * h) for e in np.eye(model.nq)])
        np.testing.assert_allclose(np.array(J(q)), fd, rtol=0, atol=1e-6)


@pytest.mark.parametrize("robot", ROBOTS)  # nq == nv and q-space = tangent space for all four
def test_translation_jacobian_matches_pinocchio(models, robot):
    model = models[robot]
    data = model.createData()
    frames = [fr.name for fr in model.frames[1:]]
    q_sym = ca.SX.sym("q", model.nq)
    outs = frame_placements_function(model, frames)(q_sym)
    J = ca.Function("J", [q_sym], [ca.jacobian(p, q_sym) for p in outs[1::2]])
    rng = np.random.default_rng(2024)
    for _ in range(5):
        q = random_q(model, rng)
        jacobians = J(q)
        for name, Jq in zip(frames, jacobians):
            ref = pin.computeFrameJacobian(model, data, q, model.getFrameId(name),
                                           pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
            np.testing.assert_allclose(np.array(Jq), ref, rtol=0, atol=1e-9, err_msg=name)


def _random_se3(rng: np.random.Generator) -> pin.SE3:
    return pin.SE3(pin.exp3(rng.normal(size=3)), rng.uniform(-0.3, 0.3, 3))


def test_other_joint_types_match_pinocchio():
    """Unbounded, unaligned, helical, translation, spherical, free-flyer and composite joints."""
    rng = np.random.default_rng(5)
    composite = pin.JointModelComposite()
    composite.addJoint(pin.JointModelRX())
    composite.addJoint(pin.JointModelPrismaticUnaligned(*_unit(rng, 3)), _random_se3(rng))
    composite.addJoint(pin.JointModelRUBZ(), _random_se3(rng))
    joints = [pin.JointModelFreeFlyer(), pin.JointModelRUBY(),
              pin.JointModelRevoluteUnaligned(*_unit(rng, 3)), pin.JointModelPZ(),
              pin.JointModelPrismaticUnaligned(*_unit(rng, 3)), pin.JointModelSpherical(),
              pin.JointModelHY(0.05), pin.JointModelHelicalUnaligned(_unit(rng, 3), -0.1),
              composite, pin.JointModelTranslation(), pin.JointModelRZ()]
    model, parent = pin.Model(), 0
    for k, joint in enumerate(joints):
        parent = model.addJoint(parent, joint, _random_se3(rng), f"j{k}")
        model.addFrame(pin.Frame(f"f{k}", parent, _random_se3(rng), pin.FrameType.OP_FRAME))
    f = frame_placements_function(model)
    for _ in range(N_CONFIGS):
        assert_frames_match(model, f, random_q(model, rng), tol=1e-10)


def test_unaligned_continuous_urdf_joint():
    """A URDF continuous joint on a skew axis (RevoluteUnboundedUnaligned: axis not in Python)."""
    urdf = """<robot name="skew">
      <link name="base"/><link name="a"/><link name="b"/><link name="tip"/>
      <joint name="c" type="continuous"><parent link="base"/><child link="a"/>
        <origin xyz="0.1 0 0.2" rpy="0.3 -0.2 0.1"/><axis xyz="0 0.6 0.8"/></joint>
      <joint name="r" type="revolute"><parent link="a"/><child link="b"/>
        <origin xyz="0 0.3 0" rpy="0 0.5 0"/><axis xyz="0.48 0.6 0.64"/>
        <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
      <joint name="t" type="fixed"><parent link="b"/><child link="tip"/>
        <origin xyz="0.05 -0.02 0.1"/></joint></robot>"""
    model = pin.buildModelFromXML(urdf)
    assert model.joints[1].shortname() == "JointModelRevoluteUnboundedUnaligned"
    f, rng = frame_placements_function(model), np.random.default_rng(11)
    for _ in range(N_CONFIGS):
        assert_frames_match(model, f, random_q(model, rng), tol=1e-10)


def test_unsupported_joint_names_joint_and_type():
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelRX(), pin.SE3.Identity(), "shoulder")
    model.addJoint(jid, pin.JointModelSphericalZYX(), pin.SE3.Identity(), "wrist_zyx")
    with pytest.raises(InvalidParameterError, match="wrist_zyx") as err:
        frame_placements_function(model)
    assert "JointModelSphericalZYX" in str(err.value)
    assert isinstance(err.value, CagegraspError)


def test_unknown_frame_raises(models):
    with pytest.raises(InvalidParameterError, match="tool1"):
        frame_placements_function(models["ur5"], ["tool1"])


def test_functions_are_cached_per_model_and_frames():
    model = load_erd_robot("ur5")
    f = frame_placements_function(model)
    assert frame_placements_function(model) is f
    g = frame_placements_function(model, ["tool0", "ee_link"])
    assert frame_placements_function(model, ("tool0", "ee_link")) is g
    assert frame_placements_function(model, ["ee_link", "tool0"]) is not g
    assert g.name_out() == ["R_tool0", "p_tool0", "R_ee_link", "p_ee_link"]
    assert joint_placements_function(model) is joint_placements_function(model)
    other = load_erd_robot("ur5")
    assert frame_placements_function(other) is not f
    key = id(model)
    del model, f, g
    gc.collect()
    assert key not in symbolic._CACHE


def test_generated_hand_frames_match_pinocchio():
    """The CasADi FK of the generated hand against pinocchio.framesForwardKinematics."""
    from cagegrasp.design.hand import load_design
    from cagegrasp.kinematics.hand_model import hand_model

    for name in ("maeda2012", "compact_gripper"):
        m = hand_model(load_design(name)).model
        data = m.createData()
        f = frame_placements_function(m)
        rng = np.random.default_rng(7)
        for _ in range(10):
            q = rng.uniform(m.lowerPositionLimit, m.upperPositionLimit)
            pin.framesForwardKinematics(m, data, q)
            out = f(q)
            names = f.name_out()
            for k in range(0, len(names), 2):
                fid = m.getFrameId(names[k][2:])
                assert np.abs(np.asarray(out[k]) - data.oMf[fid].rotation).max() < 1e-10
                assert np.abs(np.asarray(out[k + 1]).ravel() - data.oMf[fid].translation).max() < 1e-10
