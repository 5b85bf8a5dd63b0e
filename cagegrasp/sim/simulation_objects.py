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
from dataclasses import dataclass

import numpy as np

from cagegrasp.design.objects.model import ObjectModel, PrimitivePiece
from cagegrasp.exceptions import ObjectError
from cagegrasp.units import MM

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


def build_object_hand(design, q1: float, q2: float, obj: ObjectModel, T_hand_object: np.ndarray,
                      foam: float | None = None, max_strain: float | None = None):
    """``(model, spec, body id)``: the welded hand at ``(q1, q2)`` and ``obj`` at its placement."""
    from cagegrasp.kinematics.placement import quaternion_wxyz
    from cagegrasp.sim.mjcf import build_hand, import_mujoco
    mujoco = import_mujoco()
    hm = build_hand(design, q1, q2, 1.0, foam=foam, max_strain=max_strain, welded=True,
                    soft=False)
    spec = hm.spec
    spec.delete(spec.body("ball"))
    body = spec.worldbody.add_body(name="object", pos=list(T_hand_object[:3, 3] * MM),
                                   quat=list(quaternion_wxyz(T_hand_object[:3, :3])))
    body.add_freejoint(name="object")
    types = {"sphere": mujoco.mjtGeom.mjGEOM_SPHERE, "box": mujoco.mjtGeom.mjGEOM_BOX,
             "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER, "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
             "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID, "mesh": mujoco.mjtGeom.mjGEOM_MESH}
    for k, (kind, size, centre) in enumerate(_geoms(obj)):
        common = dict(name=f"object_{k}", type=types[kind], pos=list(centre), density=OBJECT_DENSITY,
                      contype=1, conaffinity=1, condim=1, friction=[0.0, 0.0, 0.0],
                      rgba=[0.2, 0.55, 0.9, 1.0])
        if kind == "mesh":
            spec.add_mesh(name=f"object_piece_{k}", uservert=list(np.asarray(size).ravel()))
            body.add_geom(meshname=f"object_piece_{k}", **common)
        else:
            body.add_geom(size=list(size), **common)
    model = spec.compile()
    return model, spec, model.body("object").id


def object_model_xml(design, q1, q2, obj, T_hand_object, foam=None, max_strain=None) -> str:
    """The MJCF of :func:`build_object_hand` (the object's pieces included)."""
    _, spec, _ = build_object_hand(design, q1, q2, obj, T_hand_object, foam, max_strain)
    return spec.to_xml()


def object_caging_test(design, q1: float, q2: float, obj: ObjectModel, T_hand_object: np.ndarray,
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
