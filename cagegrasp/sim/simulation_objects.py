"""The physics check with the real shape: an object at its placement in MuJoCo (mm, deg, s, N).

:func:`build_object_hand` takes the hand of :func:`cagegrasp.sim.mjcf.build_hand`
(fingers welded at the pose, rigid parts only, frictionless) and puts the object
in place of the ball, at its placement (docs/objects.md section 3), as a free body:

* a primitive as the MuJoCo primitive (``sphere``, ``box``, ``cylinder``,
  ``capsule``, ``ellipsoid``; MuJoCo sizes are half lengths, in m);
* a convex mesh as one mesh geom (MuJoCo collides a mesh as its convex hull);
* a non-convex mesh as its convex pieces (``ObjectModel.pieces``: primitives or
  hulls, which cover the mesh); a non-convex mesh without pieces is refused
  (its hull would fill the concavities and could cage what the real shape
  does not).

The model can be written as MJCF (:func:`object_model_xml`), the pieces included.

:func:`object_caging_test`: gravity off, a constant force of :data:`PUSH_G` times
the object's weight pushes it along each of :func:`push_directions` (the tip
opening ``+z``, the three side gaps at azimuths 60, 180, 300 deg, and those
three tilted up by 45 deg) for :data:`PUSH_SECONDS`; the object *escapes* if its
centre leaves the hand's bounding cylinder (the radius and height of every hand
geom's bounding sphere, plus the object's own support radius). Caged means no
direction escapes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from cagegrasp.design.objects.model import ObjectModel, PrimitivePiece
from cagegrasp.exceptions import ObjectError
from cagegrasp.units import MM

if TYPE_CHECKING:
    import mujoco

    from cagegrasp.design.hand import HandDesign
    from cagegrasp.sim.mjcf import MjHand
    from cagegrasp.sim.simulation import GraspTest

#: The push, in multiples of the object's weight (1 g), and how long it lasts (s).
PUSH_G, PUSH_SECONDS = 3.0, 1.5
#: The object's density (kg/m^3), as the ball of the physics check.
OBJECT_DENSITY = 500.0


@dataclass(frozen=True)
class ObjectCaging:
    """The caging test of an object: per direction, escaped or not, and the largest displacement (mm)."""

    caged: bool
    directions: tuple[tuple[float, float, float], ...]
    escaped: tuple[bool, ...]
    displacement: tuple[float, ...]

    def to_json(self) -> dict:
        return {"caged": self.caged, "directions": [list(d) for d in self.directions],
                "escaped": list(self.escaped), "max_displacement": list(self.displacement)}


def push_directions() -> list[np.ndarray]:
    out = [np.array([0.0, 0.0, 1.0])]
    for az in (60.0, 180.0, 300.0):
        a = math.radians(az)
        out.append(np.array([math.cos(a), math.sin(a), 0.0]))
        out.append(np.array([math.cos(a), math.sin(a), 1.0]) / math.sqrt(2.0))
    return out


def _geoms(obj: ObjectModel) -> list[tuple[str, object, np.ndarray]]:
    """``(type, size or vertices, centre)`` in the object frame (m)."""
    if obj.is_primitive:
        return [_primitive(obj.shape, obj.params, (0.0, 0.0, 0.0))]
    mesh = obj.trimesh()
    if mesh.is_convex:
        return [("mesh", np.asarray(mesh.convex_hull.vertices) * MM, np.zeros(3))]
    if not obj.pieces:
        raise ObjectError("object", obj.name, "a non-convex mesh needs convex pieces for MuJoCo "
                          "(its hull would fill the concavities); the bundled mug, bottle and "
                          "dumbbell have them")
    out = []
    for pc in obj.pieces:
        if isinstance(pc, PrimitivePiece):
            out.append(_primitive(pc.shape, pc.params, pc.center))
        else:
            out.append(("mesh", np.asarray(pc, float) * MM, np.zeros(3)))
    return out


def _primitive(shape, p, center):
    c = np.asarray(center, float) * MM
    if shape == "sphere":
        half = [p[0], 0.0, 0.0]
    elif shape == "box":
        half = [p[0] / 2, p[1] / 2, p[2] / 2]
    elif shape in ("cylinder", "capsule"):
        half = [p[0], p[1] / 2, 0.0]
    else:
        half = list(p)
    return shape, np.asarray(half, float) * MM, c


def _add_object(mujoco, spec, obj: ObjectModel, T_hand_object: np.ndarray, rotate_geoms: bool):
    """Add ``obj`` at its placement to ``spec`` as the free body ``object``. ``rotate_geoms``:
    the body is unrotated and its geoms carry the rotation (so a free joint set to the
    identity quaternion, as the ball's, keeps the placement); else the body is rotated."""
    from cagegrasp.kinematics.placement import quaternion_wxyz
    R = np.asarray(T_hand_object[:3, :3], float)
    q = list(quaternion_wxyz(R))
    body = spec.worldbody.add_body(name="object", pos=list(T_hand_object[:3, 3] * MM),
                                   quat=[1.0, 0.0, 0.0, 0.0] if rotate_geoms else q)
    body.add_freejoint(name="object")
    types = {"sphere": mujoco.mjtGeom.mjGEOM_SPHERE, "box": mujoco.mjtGeom.mjGEOM_BOX,
             "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER, "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
             "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID, "mesh": mujoco.mjtGeom.mjGEOM_MESH}
    for k, (kind, size, centre) in enumerate(_geoms(obj)):
        pos = R @ np.asarray(centre, float) if rotate_geoms else np.asarray(centre, float)
        common = dict(name=f"object_{k}", type=types[kind], pos=list(pos), density=OBJECT_DENSITY,
                      contype=1, conaffinity=1, condim=1, friction=[0.0, 0.0, 0.0],
                      rgba=[0.2, 0.55, 0.9, 1.0])
        if kind == "mesh":
            v = np.asarray(size, float).reshape(-1, 3)
            spec.add_mesh(name=f"object_piece_{k}",
                          uservert=list((v @ R.T if rotate_geoms else v).ravel()))
            body.add_geom(meshname=f"object_piece_{k}", **common)
        else:
            if rotate_geoms:
                common["quat"] = q
            body.add_geom(size=list(size), **common)
    return body


def build_object_hand(design: HandDesign, q1: float, q2: float, obj: ObjectModel, T_hand_object: np.ndarray,
                      foam: float | None = None, max_strain: float | None = None,
                      ) -> tuple[mujoco.MjModel, mujoco.MjSpec, int]:
    """``(model, spec, body id)``: the welded hand at ``(q1, q2)`` and ``obj`` at its placement."""
    from cagegrasp.sim.mjcf import build_hand, import_mujoco
    mujoco = import_mujoco()
    hm = build_hand(design, q1, q2, 1.0, foam=foam, max_strain=max_strain, welded=True,
                    soft=False)
    spec = hm.spec
    spec.delete(spec.body("ball"))
    _add_object(mujoco, spec, obj, T_hand_object, rotate_geoms=False)
    model = spec.compile()
    return model, spec, model.body("object").id


def object_grasp_hand(design: HandDesign, q1: float, q2: float, obj: ObjectModel, T_hand_object: np.ndarray,
                      foam: float | None = None, max_strain: float | None = None,
                      foam_stiffness: float | None = None) -> tuple[MjHand, tuple[int, ...]]:
    """``(MjHand, object geom ids)``: the grasp test's hand (position-controlled fingers,
    soft layers) of :func:`cagegrasp.sim.mjcf.build_hand` with ``obj`` in the ball's place at its
    placement; the soft layers' contact stiffness is set for the object's mass as
    ``build_hand`` sets it for the ball's (:func:`cagegrasp.sim.mjcf.set_foam_stiffness`)."""
    import dataclasses

    from cagegrasp.kinematics.urdf import JOINT_ROLES
    from cagegrasp.sim.mjcf import build_hand, import_mujoco, set_foam_stiffness
    mujoco = import_mujoco()
    hm = build_hand(design, q1, q2, 1.0, foam=foam, max_strain=max_strain,
                    foam_stiffness=foam_stiffness, welded=False, soft=True)
    spec = hm.spec
    spec.delete(spec.body("ball"))
    _add_object(mujoco, spec, obj, T_hand_object, rotate_geoms=True)
    model = spec.compile()
    bid = model.body("object").id
    k_foam = design.foam_stiffness if foam_stiffness is None else float(foam_stiffness)
    set_foam_stiffness(spec, model, bid, k_foam)
    model = spec.compile()
    name = lambda i: model.geom(i).name  # noqa: E731
    ids = lambda pred: tuple(i for i in range(model.ngeom) if pred(name(i)))  # noqa: E731
    mine = ids(lambda n: n.startswith("object_"))
    jnt = model.joint("object").id
    jq = tuple(int(model.jnt_qposadr[model.joint(joint).id]) for joint in JOINT_ROLES)
    rigid = ids(lambda n: not n.startswith("object_") and not n.endswith("_soft")
                and not n.endswith("_core"))
    out = dataclasses.replace(
        hm, model=model, spec=spec, radius=float(obj.support_radius()),
        mass=float(model.body_subtreemass[bid]), ball_body=bid, ball_geom=mine[0],
        qpos=int(model.jnt_qposadr[jnt]), dof=int(model.jnt_dofadr[jnt]), rigid=rigid,
        soft=ids(lambda n: n.endswith("_soft")), core=ids(lambda n: n.endswith("_core")),
        actuators=tuple(range(model.nu)), joints_qpos=jq)
    return out, mine


def object_grasp_test(design: HandDesign, q1: float, q2: float, obj: ObjectModel, T_hand_object: np.ndarray,
                      foam: float | None = None, max_strain: float | None = None,
                      foam_stiffness: float | None = None, record: bool = False) -> GraspTest:
    """The ball's grasp test (:func:`cagegrasp.sim.simulation.close_and_hold`) with the real shape:
    the object floats at its placement, the fingers close from the open pose (the lower
    limits) to ``(q1, q2)``, and the object is held and shaken along each direction; the
    outcome is a :class:`cagegrasp.sim.simulation.GraspTest` (``grasped``, ``caged, not
    grasped``, ``not held``, ...). The placement's closing check says the rigid parts do not
    pass through the object on the way."""
    import time

    from cagegrasp.kinematics.quantities import pose_quantities
    from cagegrasp.sim.mjcf import import_mujoco
    from cagegrasp.sim.simulation import close_and_hold, open_pose
    mujoco = import_mujoco()
    q = pose_quantities(design, q1, q2, foam, max_strain)
    wall0 = time.perf_counter()
    hm, mine = object_grasp_hand(design, q.q1, q.q2, obj, T_hand_object, q.foam, q.max_strain,
                                 foam_stiffness)
    data = mujoco.MjData(hm.model)
    qo = open_pose(design)
    hm.set_pose(data, *qo)
    start = np.asarray(T_hand_object[:3, 3], float)
    return close_and_hold(mujoco, hm, data, (q.q1, q.q2), qo, start, record, wall0,
                          body_geoms=mine)


def object_model_xml(design: HandDesign, q1: float, q2: float, obj: ObjectModel, T_hand_object: np.ndarray,
                     foam: float | None = None, max_strain: float | None = None) -> str:
    """The MJCF of :func:`build_object_hand` (the object's pieces included)."""
    _, spec, _ = build_object_hand(design, q1, q2, obj, T_hand_object, foam, max_strain)
    return spec.to_xml()


def object_caging_test(design: HandDesign, q1: float, q2: float, obj: ObjectModel, T_hand_object: np.ndarray,
                       foam: float | None = None, max_strain: float | None = None) -> ObjectCaging:
    """The caging test of the module docstring."""
    from cagegrasp.sim.mjcf import import_mujoco
    mujoco = import_mujoco()
    model, _, bid = build_object_hand(design, q1, q2, obj, T_hand_object, foam, max_strain)
    model.opt.gravity[:] = 0.0
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    hand = [i for i in range(model.ngeom) if model.geom_bodyid[i] != bid]
    r_ext = max(np.hypot(*data.geom_xpos[i][:2]) + model.geom_rbound[i] for i in hand)
    z_top = max(data.geom_xpos[i][2] + model.geom_rbound[i] for i in hand)
    reach = obj.support_radius() * MM
    mass = float(model.body_subtreemass[bid])
    start = data.xpos[bid].copy()
    steps = int(round(PUSH_SECONDS / model.opt.timestep))
    dirs, esc, disp = [], [], []
    for d in push_directions():
        mujoco.mj_resetData(model, data)
        data.xfrc_applied[bid, :3] = PUSH_G * 9.81 * mass * d
        out, far = False, 0.0
        for _ in range(steps // 50):
            mujoco.mj_step(model, data, nstep=50)
            p = data.xpos[bid]
            far = max(far, float(np.linalg.norm(p - start)))
            if np.hypot(p[0], p[1]) > r_ext + reach or p[2] > z_top + reach:
                out = True
                break
        dirs.append(tuple(float(x) for x in d))
        esc.append(out)
        disp.append(far / MM)
    return ObjectCaging(not any(esc), tuple(dirs), tuple(esc), tuple(disp))


@dataclass(frozen=True)
class SphereVerdict:
    """The sphere's verdict for a scaled object against MuJoCo's outcome with the real shape.

    ``radius``: the certain inscribed radius (mm); ``sphere_holds``: the conditions at the
    pose for that radius; ``clearance``: the placement's (mm), None without one; ``caged``,
    ``grasp``: the caging test and the grasp test's status (None: not simulated).
    """

    name: str
    scale: float
    radius: float
    sphere_holds: bool
    clearance: float | None
    caged: bool | None
    grasp: str | None

    @property
    def held(self) -> bool | None:
        """MuJoCo's counterpart of the sphere's claim: caged by the rigid parts (the caging
        test) and grasped by the soft parts (the grasp test); None: not simulated."""
        return None if self.grasp is None else bool(self.caged and self.grasp == "grasped")

    @property
    def agrees(self) -> bool | None:
        """Whether the sphere's verdict matches :attr:`held` (None: not simulated)."""
        return None if self.held is None else self.sphere_holds == self.held


def sphere_against_mujoco(design: HandDesign, specs: Sequence[str], scales: Sequence[float],
                          pose: tuple[float, float] = (0.0, 35.0), grasp: bool = True,
                          foam: float | None = None, max_strain: float | None = None) -> list[SphereVerdict]:
    """How conservative the sphere is (docs/objects.md): for each object of ``specs`` scaled
    by each of ``scales`` about its frame's origin, the sphere's verdict at ``pose`` (deg)
    against the caging test and (``grasp``) the grasp test with the real shape at its
    placement. Where there is no placement nothing is simulated."""
    from cagegrasp.design.objects import inscribed_sphere, load_object
    from cagegrasp.kinematics.placement import Placement, search_placement
    from cagegrasp.kinematics.quantities import check_pose
    rows = []
    for spec in specs:
        base = load_object(spec)
        for k in scales:
            obj = base.scaled(float(k))
            ins = inscribed_sphere(obj)
            r = float(ins.best.certain)
            holds = bool(check_pose(design, *pose, radius=r, foam=foam, max_strain=max_strain).holds)
            pl = search_placement(design, obj, ins, *pose, foam, max_strain)
            if not isinstance(pl, Placement):
                rows.append(SphereVerdict(base.name, float(k), r, holds, None, None, None))
                continue
            caged = object_caging_test(design, *pose, obj, pl.T_hand_object, foam, max_strain).caged
            g = (object_grasp_test(design, *pose, obj, pl.T_hand_object, foam, max_strain).status
                 if grasp else None)
            rows.append(SphereVerdict(base.name, float(k), r, holds, float(pl.clearance), caged, g))
    return rows
