"""The MuJoCo model of the hand and a ball, built from the project's URDF (MjSpec).

This module is the MuJoCo boundary of the project: its functions take and
return millimetres and degrees, MuJoCo works in metres and radians, and the
conversion happens here only (through :mod:`cagegrasp.units`). The hand is never written by
hand: :func:`cagegrasp.kinematics.urdf.hand_urdf` gives the URDF (collision
geometry only; MuJoCo's URDF importer discards visuals and fuses the fixed base
links into the world), ``mujoco.MjSpec.from_string`` reads it, and the spec is
edited:

* **pose.** ``welded=True`` (caging test): every finger joint is removed and its
  child body turned about the joint axis by the pose angle, so the fingers are
  part of the world (no degree of freedom). ``welded=False`` (grasp test): the
  joints stay, each gets a position actuator (``kp`` :data:`KP`, ``kv``
  :data:`KV`, control range = the design's joint limits, force range = the
  URDF's effort limit) and the finger bodies are gravity-compensated, so the
  palm and the fingers hold the commanded pose like the paper's
  position-controlled hand.
* **rigid parts** (the cuboids, knuckles and palm): stiff contacts,
  ``solref`` :data:`RIGID_SOLREF`, ``solimp`` :data:`RIGID_SOLIMP`; MuJoCo's
  documented rest penetration ``r = a (1 - d) timeconst^2`` is 0.0004 mm
  under 1 g (docs/simulation.md).
* **soft parts** (the cylinders ``f*_link*_soft``): off (``soft=False``,
  caging test: contype = conaffinity = 0, kept as visuals in group 3), or a
  compliant layer (``soft=True``): MuJoCo's soft contact in the direct
  ``solref = (-stiffness, -damping)`` form, with ``solimp`` rising from
  :data:`FOAM_D0` at first touch to :data:`FOAM_DW` at the usable depth
  ``foam * max_strain`` (the solimp width), and inside it an *incompressible
  core*: a stiff cylinder of radius ``thickness/2 + (1 - max_strain) foam``
  coaxial with the soft one (the effective rigid body of the geometry),
  reached exactly when the layer is compressed by its usable depth. The direct
  stiffness is set per geom so that the layer's normal stiffness at small
  compression is the design's ``foam_stiffness`` (N/mm), by
  ``K(r) = stiffness d(r)^2 / (d_w^2 (1 - d(r)) w)`` with ``w`` the contact's
  inverse weight (:func:`foam_stiffness_at`).
* **ball.** A free body with a sphere of the given radius, density
  :data:`BALL_DENSITY`, raised for a small ball so that its moment of inertia
  ``0.4 m r^2`` is at least :data:`BALL_MIN_INERTIA` (MuJoCo refuses a moving
  body below ``mjMINVAL = 1e-15``; below about 0.26 mm a ball of
  :data:`BALL_DENSITY` would be one). The tests are independent of the ball's
  mass: gravity is an acceleration, the drag and the pulses are set from the
  ball's weight, and the contacts' ``solref``/``solimp`` act on accelerations.
  It has the lowest priority, so every contact takes the
  hand geom's parameters. Its free joint has a viscous damping set by
  :func:`set_ball_damping` (a terminal speed under 1 g).

* **inertias.** The URDF's link inertias (of a cuboid) are kept, with every
  principal moment raised to at least :data:`INERTIA_FLOOR` times the largest
  one: the moment about the long axis of a very thin link (``m (t^2 + w^2) /
  12``) is otherwise below what MuJoCo's eigenvalue check accepts. The fingers
  are welded or position-controlled (their drive's armature :data:`ARMATURE`
  dominates), so the change has no effect on the tests.

Only the ball collides with the hand (hand geoms: contype 0, conaffinity 1;
ball: contype 1, conaffinity 1).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from cagegrasp.design.hand import HandDesign, check_positive
from cagegrasp.exceptions import InputError
from cagegrasp.kinematics.urdf import JOINT_ROLES, hand_urdf
from cagegrasp.tolerances import LENGTH_EPS
from cagegrasp.units import DEG, MM

if TYPE_CHECKING:
    from types import ModuleType

    import mujoco

G = 9.81  #: gravity (m/s^2)

TIMESTEP = 1e-3  #: s  # tol-ok: the integrator's step, a model setting
RIGID_SOLREF = (0.002, 1.0)  #: (timeconst s, dampratio): 2 timesteps, critically damped
RIGID_SOLIMP = (0.99, 0.99, 0.001, 0.5, 2.0)  #: constant impedance 0.99
FOAM_D0, FOAM_DW = 0.9, 0.99  #: impedance of the soft layer at first touch / at its usable depth
FOAM_MIDPOINT, FOAM_POWER = 0.5, 2.0  #: MuJoCo's default sigmoid shape
FOAM_FRICTION = 1.0  #: urethane foam on a ball (tangential coefficient)
RIGID_FRICTION = 0.5  #: rigid links on a ball in the grasp test (the caging test is frictionless)
BALL_DENSITY = 500.0  #: kg/m^3: a light ball (a softball of 42.5 mm is about 0.16 kg)
#: kg m^2: the smallest ball inertia (100 x MuJoCo's mjMINVAL)
BALL_MIN_INERTIA = 1e-13  # tol-ok: a floor of the model, sized to MuJoCo's mjMINVAL
#: a link's smallest principal moment, relative to its largest
INERTIA_FLOOR = 1e-6  # tol-ok: a floor of the model (a thin link's inertia), not a tolerance
KP = 500.0  #: N m / rad, position gain of the finger actuators
KV = 5.0  #: N m s / rad, their damping (about critical with the armature below)
ARMATURE = 0.01  #: kg m^2, reflected inertia of each finger joint's drive
IMPRATIO = 10.0  #: friction-to-normal impedance ratio (elliptic cones), limits slip
NOSLIP_ITERATIONS = 10  #: the noslip post-processing of friction forces (suppresses creep)


class MissingExtraError(InputError):
    """MuJoCo is not installed: the ``sim`` extra is needed."""

    def __init__(self):
        super().__init__("the physics check needs MuJoCo: pip install 'cagegrasp[sim]' "
                         "(the 'sim' extra)")


def import_mujoco() -> ModuleType:
    """``mujoco``, or :class:`MissingExtraError` naming the extra."""
    try:
        import mujoco
    except ImportError:
        raise MissingExtraError() from None
    return mujoco


def foam_direct_stiffness(k_foam_n_per_mm: float, inv_weight: float) -> float:
    """The direct ``solref`` stiffness (1/s^2) for a layer of stiffness ``k_foam`` (N/mm).

    At rest MuJoCo's contact force is ``f = D a_ref`` with ``D = d / ((1 - d) w)``
    and ``a_ref = -k r``, ``k = stiffness d / d_w^2`` (direct format), so
    ``f / r = stiffness d^2 / (d_w^2 (1 - d) w)``; at first touch ``d = d_0``.
    """
    k = k_foam_n_per_mm / MM  # N/m
    return k * FOAM_DW ** 2 * (1.0 - FOAM_D0) * inv_weight / FOAM_D0 ** 2


def impedance(r_m: float, width_m: float, d0: float = FOAM_D0, dw: float = FOAM_DW,
              mid: float = FOAM_MIDPOINT, power: float = FOAM_POWER) -> float:
    """MuJoCo's impedance ``d(r)`` (solimp sigmoid) at penetration ``r`` (m)."""
    if width_m <= 0 or r_m >= width_m:
        return dw
    x = max(r_m, 0.0) / width_m
    if x <= mid:
        y = x ** power / mid ** (power - 1)
    else:
        y = 1.0 - (1.0 - x) ** power / (1.0 - mid) ** (power - 1)
    return d0 + y * (dw - d0)


def foam_stiffness_at(r_mm: float, k_foam: float, usable_mm: float) -> float:
    """The soft layer's secant stiffness ``f / r`` (N/mm) at a compression ``r_mm``.

    ``k_foam`` is the stiffness at first touch (the design's ``foam_stiffness``);
    the layer stiffens as MuJoCo's impedance rises over the usable depth:
    ``K(r) = K_0 (d(r) / d_0)^2 (1 - d_0) / (1 - d(r))``.
    """
    d = impedance(r_mm * MM, usable_mm * MM)
    return k_foam * (d / FOAM_D0) ** 2 * (1.0 - FOAM_D0) / (1.0 - d)


@dataclass(frozen=True)
class MjHand:
    """A compiled MuJoCo hand-and-ball model and the indices the simulation needs (the
    Pinocchio model of the same hand is :class:`cagegrasp.kinematics.hand_model.HandModel`).

    Attributes:
        model: the ``mujoco.MjModel``; spec: the ``mujoco.MjSpec`` it came from.
        radius: the ball's radius (mm); mass: its mass (kg).
        ball_body, ball_geom: ids; qpos, dof: the free joint's addresses.
        rigid, soft, core: geom ids of the rigid parts, the soft layers, the cores.
        actuators: actuator ids ``f{i}_q{k}`` in joint order (empty when welded).
        joints_qpos: qpos addresses of the finger joints (empty when welded).
        extent: ``(r_max, z_max)`` (mm), the hand's horizontal radius and top
            (from MuJoCo's bounding spheres of the hand geoms).
        welded, soft_on: how it was built.
    """

    model: object
    spec: object
    radius: float
    mass: float
    ball_body: int
    ball_geom: int
    qpos: int
    dof: int
    rigid: tuple
    soft: tuple
    core: tuple
    actuators: tuple
    joints_qpos: tuple
    extent: tuple
    welded: bool
    soft_on: bool

    # -- mm accessors -----------------------------------------------------------
    def ball_position(self, data: mujoco.MjData) -> np.ndarray:
        """The ball's centre (mm)."""
        return np.array(data.qpos[self.qpos:self.qpos + 3]) / MM

    def set_ball(self, data: mujoco.MjData, centre_mm: Sequence[float],
                 velocity_mm_s: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        """Place the ball at ``centre_mm`` (mm), unrotated, with a velocity (mm/s)."""
        data.qpos[self.qpos:self.qpos + 3] = np.asarray(centre_mm, float) * MM
        data.qpos[self.qpos + 3:self.qpos + 7] = (1.0, 0.0, 0.0, 0.0)
        data.qvel[self.dof:self.dof + 6] = 0.0
        data.qvel[self.dof:self.dof + 3] = np.asarray(velocity_mm_s, float) * MM

    def set_gravity(self, direction: Sequence[float], g_multiple: float = 1.0) -> None:
        """Gravity ``g_multiple * 9.81 m/s^2`` along the unit ``direction`` (palm frame)."""
        self.model.opt.gravity[:] = G * g_multiple * np.asarray(direction, float)

    def set_ball_damping(self, terminal_speed_mm_s: float) -> None:
        """A viscous drag on the ball: under 1 g its terminal speed is ``terminal_speed`` (mm/s)."""
        c = self.mass * G / (terminal_speed_mm_s * MM)
        self.model.dof_damping[self.dof:self.dof + 3] = c
        inertia = 0.4 * self.mass * (self.radius * MM) ** 2
        self.model.dof_damping[self.dof + 3:self.dof + 6] = c * inertia / self.mass

    def set_pose(self, data: mujoco.MjData, q1_deg: float, q2_deg: float, ctrl: bool = True) -> None:
        """Finger joints (and, with ``ctrl``, the actuator targets) at ``(q1, q2)`` (deg)."""
        for k, adr in enumerate(self.joints_qpos):
            data.qpos[adr] = (q1_deg if k % 2 == 0 else q2_deg) * DEG
        if ctrl:
            self.set_targets(data, q1_deg, q2_deg)

    def set_targets(self, data: mujoco.MjData, q1_deg: float, q2_deg: float) -> None:
        for k, a in enumerate(self.actuators):
            data.ctrl[a] = (q1_deg if k % 2 == 0 else q2_deg) * DEG

    def joint_angles(self, data: mujoco.MjData) -> np.ndarray:
        """The finger joint angles (deg), in joint order ``f0_q1, f0_q2, ...``."""
        return np.array([data.qpos[a] for a in self.joints_qpos]) / DEG

    def clearance(self, data: mujoco.MjData, geoms: Sequence[int] | None = None) -> float:
        """The ball's smallest surface distance to the given hand geoms (mm; < 0: overlap).

        Uses MuJoCo's own distance (``mj_geomDistance``) after ``mj_kinematics``; its
        search distance covers the hand and the ball whatever their size (at least 1 m).
        """
        import mujoco

        mujoco.mj_kinematics(self.model, data)
        geoms = self.rigid + self.core if geoms is None else geoms
        fromto = np.zeros(6)
        distmax = max(1.0, 4.0 * (max(self.extent) + self.radius) * MM)
        return min(mujoco.mj_geomDistance(self.model, data, self.ball_geom, g, distmax, fromto)
                   for g in geoms) / MM

    def to_xml(self) -> str:
        """The MJCF of this model (loadable with ``mujoco.MjModel.from_xml_string``)."""
        return self.spec.to_xml()


def _axis_angle_quat(mujoco, axis, angle):
    q = np.zeros(4)
    mujoco.mju_axisAngle2Quat(q, np.asarray(axis, float), float(angle))
    return q


def ball_density(radius_mm: float) -> float:
    """The ball's density (kg/m^3): :data:`BALL_DENSITY`, or more for a ball so small that its
    inertia ``0.4 m r^2`` would be below :data:`BALL_MIN_INERTIA` (module docstring)."""
    r = radius_mm * MM
    return max(BALL_DENSITY, BALL_MIN_INERTIA / (0.4 * (4.0 / 3.0) * math.pi * r ** 5))


def build_hand(design: HandDesign, q1_deg: float, q2_deg: float, radius: float, *,
               foam: float | None = None, max_strain: float | None = None,
               foam_stiffness: float | None = None, welded: bool = True,
               soft: bool = False, start: Sequence[float] = (0.0, 0.0, 0.0)) -> MjHand:
    """The hand at pose ``(q1, q2)`` (deg) and a ball of ``radius`` (mm) at ``start`` (mm).

    Args:
        design: the hand (foam, max_strain and foam_stiffness default to the design's).
        welded: fingers welded at the pose (caging test) or position-controlled
            with targets at the pose (grasp test); see the module docstring.
        soft: the soft layers and their incompressible cores collide.

    Built in four steps from the URDF: the pose (:func:`_pose`), the actuators
    (:func:`_actuators`), the contacts (:func:`_contacts`) and the ball. The pose is not
    validated here (see :func:`cagegrasp.kinematics.quantities.pose_quantities`).
    """
    mujoco = import_mujoco()
    radius = check_positive("radius", radius)
    f = design.foam if foam is None else float(foam)
    s = design.max_strain if max_strain is None else float(max_strain)
    k_foam = design.foam_stiffness if foam_stiffness is None else float(foam_stiffness)
    spec = _hand_spec(mujoco, design, f)
    _pose(mujoco, spec, q1_deg, q2_deg, welded)
    if not welded:
        _actuators(mujoco, spec)
    _contacts(spec, design, f, s, soft)
    ball = spec.worldbody.add_body(name="ball", pos=list(np.asarray(start, float) * MM))
    ball.add_freejoint(name="ball")
    ball.add_geom(name="ball", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius * MM, 0, 0],
                  density=ball_density(radius), priority=0, contype=1, conaffinity=1, condim=1,
                  friction=[0.0, 0.0, 0.0], rgba=[0.2, 0.55, 0.9, 1.0])
    model = spec.compile()
    if soft:  # the direct stiffness needs the contacts' inverse weights (body_invweight0)
        set_foam_stiffness(spec, model, model.body("ball").id, k_foam)
        model = spec.compile()
    return _hand_indices(mujoco, model, spec, radius, welded, soft)


def _hand_spec(mujoco, design: HandDesign, foam: float):
    """The MjSpec of the design's URDF (collision geometry only) with the solver options."""
    spec = mujoco.MjSpec.from_string(hand_urdf(design, foam, visuals=False))
    for body in spec.bodies:  # thin links: moments MuJoCo accepts (module docstring)
        full = np.array(body.fullinertia, float)
        if body.mass > 0.0 and full[:3].max() > 0.0 and not np.any(full[3:]):
            full[:3] = np.maximum(full[:3], INERTIA_FLOOR * full[:3].max())
            body.fullinertia = list(full)
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = IMPRATIO
    spec.option.noslip_iterations = NOSLIP_ITERATIONS
    spec.option.gravity = [0.0, 0.0, -G]
    return spec


def _pose(mujoco, spec, q1_deg: float, q2_deg: float, welded: bool) -> None:
    """Each finger joint (by its role, :data:`~cagegrasp.kinematics.urdf.JOINT_ROLES`) welded at
    the pose, or kept free with its armature and gravity compensation."""
    pose = {1: q1_deg * DEG, 2: q2_deg * DEG}
    for joint in list(spec.joints):
        _, k = JOINT_ROLES[joint.name]
        if welded:
            body = joint.parent
            body.quat = _mul(mujoco, np.array(body.quat), _axis_angle_quat(mujoco, joint.axis, pose[k]))
            spec.delete(joint)
        else:
            joint.armature = ARMATURE
            joint.parent.gravcomp = 1.0


def _actuators(mujoco, spec) -> None:
    """A position servo per finger joint within its limits; its force range is the joint's
    effort limit as MuJoCo read it from the URDF (``actfrcrange``)."""
    for joint in spec.joints:
        act = spec.add_actuator(name=joint.name, target=joint.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=KP, kv=KV)
        act.ctrllimited = 1
        act.ctrlrange = list(joint.range)
        act.forcelimited = 1
        act.forcerange = list(joint.actfrcrange)


def _contacts(spec, design: HandDesign, foam: float, max_strain: float, soft: bool) -> None:
    """The contact parameters of every hand geom (module docstring): the soft layers (off, or
    soft contacts over ``foam * max_strain`` with an incompressible core), the rigid parts."""
    rigid_rgba, soft_rgba, core_rgba = [0.35, 0.38, 0.45, 1.0], [0.95, 0.75, 0.3, 0.35], [0.8, 0.5, 0.2, 0.6]
    width = max_strain * foam * MM
    core_radius = design.effective_radius(foam, max_strain) * MM
    for g in list(spec.geoms):
        g.priority = 1
        g.contype, g.conaffinity = 0, 1
        if g.name.endswith("_soft"):
            g.rgba = soft_rgba
            g.group = 3 if not soft else 1
            g.friction = [FOAM_FRICTION, 0.005, 0.0001]
            g.condim = 3
            if not soft:
                g.contype = g.conaffinity = 0
            else:
                floor = 1e-6  # tol-ok: m, MuJoCo needs a positive solimp width
                g.solimp = [FOAM_D0, FOAM_DW, max(width, floor), FOAM_MIDPOINT, FOAM_POWER]
                if (1.0 - max_strain) * foam > LENGTH_EPS:
                    g.parent.add_geom(name=g.name[:-5] + "_core", type=g.type,
                                      size=[core_radius, g.size[1], 0.0], pos=list(g.pos),
                                      quat=list(g.quat), rgba=core_rgba)
        else:
            g.rgba = rigid_rgba
    for g in list(spec.geoms):
        if g.name.endswith("_soft"):
            continue
        g.priority, g.contype, g.conaffinity = 1, 0, 1
        g.solref, g.solimp = list(RIGID_SOLREF), list(RIGID_SOLIMP)
        g.friction = [RIGID_FRICTION, 0.005, 0.0001]
        g.condim = 3 if soft else 1
        g.group = 0 if not g.name.endswith("_core") else 2
        g.density = 0.0


def set_foam_stiffness(spec: mujoco.MjSpec, model: mujoco.MjModel, body_id: int, k_foam: float) -> None:
    """Each soft layer's direct stiffness against the body ``body_id`` (the ball, or an object in
    its place), from the contacts' inverse weights of the compiled ``model``
    (:func:`foam_direct_stiffness`); compile ``spec`` again to apply it."""
    for g in spec.geoms:
        if g.name.endswith("_soft"):
            gid = model.geom(g.name).id
            w = model.body_invweight0[body_id, 0] + model.body_invweight0[model.geom_bodyid[gid], 0]
            stiff = foam_direct_stiffness(k_foam, w)
            g.solref = [-stiff, -2.0 * math.sqrt(stiff)]


def _hand_indices(mujoco, model, spec, radius: float, welded: bool, soft: bool) -> MjHand:
    """The :class:`MjHand` of a compiled model: its ids, addresses and extent."""
    ids = lambda pred: tuple(i for i in range(model.ngeom) if pred(model.geom(i).name))  # noqa: E731
    ball_body = model.body("ball").id
    jnt = model.joint("ball").id
    hand = [i for i in range(model.ngeom) if model.geom(i).name != "ball"]
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    r_ext = max(np.hypot(*data.geom_xpos[i][:2]) + model.geom_rbound[i] for i in hand) / MM
    z_top = max(data.geom_xpos[i][2] + model.geom_rbound[i] for i in hand) / MM
    return MjHand(
        model=model, spec=spec, radius=radius, mass=float(model.body_mass[ball_body]),
        ball_body=ball_body, ball_geom=model.geom("ball").id, qpos=int(model.jnt_qposadr[jnt]),
        dof=int(model.jnt_dofadr[jnt]),
        rigid=ids(lambda n: n != "ball" and not n.endswith("_soft") and not n.endswith("_core")),
        soft=ids(lambda n: n.endswith("_soft")) if soft else (), core=ids(lambda n: n.endswith("_core")),
        actuators=tuple(range(model.nu)),
        joints_qpos=() if welded else tuple(model.jnt_qposadr[model.joint(name).id] for name in JOINT_ROLES),
        extent=(r_ext, z_top), welded=welded, soft_on=soft)


def _mul(mujoco, a, b):
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.asarray(a, float), np.asarray(b, float))
    return out


# ----------------------------------------------------------------- the planar check
@dataclass(frozen=True)
class DiscModel(MjHand):
    """Three fixed vertical cylinders and a puck kept in the plane ``z = 0`` (two slides)."""

    def ball_position(self, data: mujoco.MjData) -> np.ndarray:
        return np.array([data.qpos[self.qpos], data.qpos[self.qpos + 1], 0.0]) / MM

    def set_ball(self, data: mujoco.MjData, centre_mm: Sequence[float],
                 velocity_mm_s: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        data.qpos[self.qpos:self.qpos + 2] = np.asarray(centre_mm, float)[:2] * MM
        data.qvel[self.dof:self.dof + 2] = np.asarray(velocity_mm_s, float)[:2] * MM

    def set_ball_damping(self, terminal_speed_mm_s: float) -> None:
        self.model.dof_damping[self.dof:self.dof + 2] = self.mass * G / (terminal_speed_mm_s * MM)


def build_discs(centres_mm: np.ndarray, r_rigid: float, radius: float) -> DiscModel:
    """Three vertical cylinders of radius ``r_rigid`` at ``centres_mm`` (3, 2) and a puck (mm).

    The puck is a sphere on two slide joints (x, y) in the plane of the
    cylinders' mid-height: its section by that plane is the disc object, and
    every contact normal is horizontal, so this is the planar problem exactly.
    The escape radius of the extent is the circle through the centres: a puck
    whose centre is outside it has passed between two robots.
    """
    mujoco = import_mujoco()
    radius = check_positive("radius", radius)
    centres = np.asarray(centres_mm, float)
    spec = mujoco.MjSpec()
    spec.modelname = "three_disc_robots"
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, 0.0]
    half = 2.0 * (radius + r_rigid) * MM
    for i, (x, y) in enumerate(centres):
        spec.worldbody.add_geom(name=f"robot{i + 1}", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                                size=[r_rigid * MM, half, 0.0], pos=[x * MM, y * MM, 0.0],
                                priority=1, contype=0, conaffinity=1, condim=1,
                                solref=list(RIGID_SOLREF), solimp=list(RIGID_SOLIMP),
                                rgba=[0.35, 0.38, 0.45, 1.0])
    puck = spec.worldbody.add_body(name="ball")
    for axis, name in (((1, 0, 0), "ball_x"), ((0, 1, 0), "ball_y")):
        puck.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=list(axis))
    puck.add_geom(name="ball", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius * MM, 0, 0],
                  density=ball_density(radius), priority=0, contype=1, conaffinity=1, condim=1,
                  rgba=[0.2, 0.55, 0.9, 1.0])
    model = spec.compile()
    jnt = model.joint("ball_x").id
    rigid = tuple(model.geom(f"robot{i + 1}").id for i in range(len(centres)))
    circum = float(np.max(np.linalg.norm(centres, axis=1)))
    body = model.body("ball").id
    return DiscModel(model=model, spec=spec, radius=radius, mass=float(model.body_mass[body]),
                     ball_body=body, ball_geom=model.geom("ball").id, qpos=int(model.jnt_qposadr[jnt]),
                     dof=int(model.jnt_dofadr[jnt]), rigid=rigid, soft=(), core=(), actuators=(),
                     joints_qpos=(), extent=(circum - radius, math.inf), welded=True, soft_on=False)
