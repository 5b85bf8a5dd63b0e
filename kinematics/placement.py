"""Placement: the real shape of an object against the hand's rigid parts (docs/objects.md section 3).

A **placement** is the object's pose in the hand frame H (docs/geometry.md
section 1): ``p_hand = R p_object + t``, stored as the 4x4 ``T_hand_object`` in mm.
The centre of one of the object's inscribed spheres lies on the hand axis at a
height ``z`` where the ball of that radius clears the effective rigid bodies and
the palm, in the connected stretch of such heights that holds the best one (the
cage pocket of docs/geometry.md section 6 is entered there).

**The rigid parts** (coal shapes, mm, in H): every finger's three link cuboids, the
coaxial cylinders of the effective rigid bodies (radius ``thickness/2 + (1 -
max_strain) foam``, docs/geometry.md section 2) where they reach beyond the cuboid,
the knuckle cylinders, and the palm plate. The soft parts may overlap the object:
that is the grasp.

**Fit** (:func:`fit`): the smallest signed distance between the object and a rigid
part (coal's GJK/EPA, negative for a penetration, less
:data:`~cagegrasp.tolerances.COAL_DISTANCE_TOL` so that it is a lower bound). A primitive is a coal primitive
and a convex mesh its convex hull, both solids, so containment is a penetration.
A non-convex mesh is a BVH of its triangles, a surface only: a part wholly inside
it has a positive surface distance, so the centre of every part inside the
object's bounding box is also tested by the generalised winding number
(:func:`~cagegrasp.design.objects.inscribed.winding_number`); a part inside counts
as a penetration of ``-distance``.

**Closing** (:func:`closing_clearance`): the path is the joint angles interpolated
linearly from the open pose (the lower joint limits, as the physics check) to the
grasp pose, ``q(s) = q_open + s (q_grasp - q_open)``, ``s in [0, 1]``, the object
fixed at its placement. Every point of a moving part moves at most
``V = |dq1| R1 + |dq2| R2`` mm per unit of ``s`` (``dq`` in rad, ``R1 = l1 + l2 +
r_part`` and ``R2 = l2 + r_part`` bound a part point's distance from the joint
axes; ``r_part`` the largest half thickness of a part): with clearance ``c_k`` at
``s_k``, the next sample is ``s_k + c_k / (2 V)``, so no part can reach the object
in between, and ``(c_k + c_{k+1} - V (s_{k+1} - s_k)) / 2`` is a lower bound of
the clearance on the step. A clearance below :data:`CLOSING_MIN` mm ends the
check as a contact.

**Search** (:func:`search_placement`): orientations ``R = Rz(phi) Ry(theta)
Rz(psi)``, ``phi`` in ``[0, 120)`` deg (the hand's three-fold symmetry), a fixed
grid reduced by the object's own symmetry; each at the sphere's best height, then
a pattern search on ``(phi, theta, psi, z)`` from the best ones, then the closing
check. The placement with the largest clearance that passes both is returned.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cagegrasp.design.hand import HandDesign
from cagegrasp.design.objects import Inscribed, ObjectModel, Sphere
from cagegrasp.design.objects.model import PrimitivePiece
from cagegrasp.tolerances import (
    CLOSING_MIN,
    COAL_DISTANCE_TOL,
    FEATURE_REL,
    GRID_END_EPS,
    LENGTH_EPS,
    MESH_BOUNDS_PAD,
    ROOM_EPS,
)
from cagegrasp.units import DEG, M_TO_MM

#: Orientation grid (deg): phi in [0, 120), theta in [0, 180], psi in [0, 360).
PHI_STEP, THETA_STEP, PSI_STEP = 30.0, 22.5, 30.0
#: Heights (on-axis) tried per orientation in the refinement, and their first step (mm).
Z_STEP = 4.0
#: The most closing checks made before a search gives up.
MAX_CLOSING_CHECKS = 6
LINK_NAMES = ("base link", "proximal link", "distal link")


@dataclass(frozen=True)
class Part:
    """A rigid part: its name, coal shape and placement in H (mm)."""

    name: str
    shape: object
    R: np.ndarray
    p: np.ndarray
    moving: bool
    radius: float = math.inf        # of a ball about ``p`` that holds the part (mm)
    tf: object = None               # the coal transform of (R, p)


@dataclass(frozen=True)
class Contact:
    """The smallest signed distance (mm) between the object and a rigid part, and where."""

    clearance: float
    part: str
    point_object: tuple[float, float, float]  # nearest point on the object (object frame, mm)


@dataclass(frozen=True)
class Placement:
    """The object's pose in H, its clearances (mm) and the sphere it was placed by.

    ``T_hand_object`` maps object coordinates to the hand frame (mm):
    ``[p_hand; 1] = T_hand_object [p_object; 1]``. ``T_object_palm`` is its inverse
    (the palm frame is H). ``quaternion_wxyz`` is the rotation of ``T_hand_object``
    (Hamilton convention, ``w >= 0``), ``position`` its translation.
    """

    T_hand_object: np.ndarray
    fit_clearance: float
    closing_clearance: float
    nearest: str
    sphere: Sphere
    height: float
    pose: tuple[float, float]

    @property
    def clearance(self) -> float:
        """The smallest distance (mm) to a rigid part: at the grasp pose and along the closing path."""
        return min(self.fit_clearance, self.closing_clearance)

    @property
    def T_object_palm(self) -> np.ndarray:
        return invert(self.T_hand_object)

    @property
    def position(self) -> np.ndarray:
        return self.T_hand_object[:3, 3].copy()

    @property
    def quaternion_wxyz(self) -> np.ndarray:
        return quaternion_wxyz(self.T_hand_object[:3, :3])

    def to_json(self) -> dict:
        return {"T_hand_object": self.T_hand_object.tolist(),
                "T_object_palm": self.T_object_palm.tolist(),
                "quaternion_wxyz": self.quaternion_wxyz.tolist(),
                "position": self.position.tolist(),
                "clearance": float(self.clearance),
                "fit_clearance": float(self.fit_clearance),
                "closing_clearance": float(self.closing_clearance),
                "nearest_part": self.nearest,
                "sphere_center_height": float(self.height)}


@dataclass(frozen=True)
class NoPlacement:
    """No placement: what blocks the best one tried (``limiting``), and its clearance (mm)."""

    limiting: str
    best_clearance: float
    part: str
    T_hand_object: np.ndarray | None = None


# ----------------------------------------------------------------- transforms
def invert(T: np.ndarray) -> np.ndarray:
    """The inverse of a rigid transform (4x4)."""
    R, t = T[:3, :3], T[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ t
    return out


def quaternion_wxyz(R: np.ndarray) -> np.ndarray:
    """The unit quaternion (w, x, y, z), ``w >= 0``, of a rotation matrix."""
    from scipy.spatial.transform import Rotation
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    q = np.array([w, x, y, z])
    return -q if q[0] < 0 else q


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def euler_zyz(phi: float, theta: float, psi: float) -> np.ndarray:
    """``Rz(phi) Ry(theta) Rz(psi)`` (deg)."""
    return rot_z(phi * DEG) @ rot_y(theta * DEG) @ rot_z(psi * DEG)


def transform(R: np.ndarray, p: Sequence[float] | np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


# ----------------------------------------------------------------- the rigid parts
def _coal_transform(R, p):
    import coal
    T = coal.Transform3s()
    T.setRotation(np.asarray(R, float))
    T.setTranslation(np.asarray(p, float))
    return T


def _part(name, shape, R, p, moving, radius):
    return Part(name, shape, R, p, moving, radius, _coal_transform(R, p))


def rigid_parts(design: HandDesign, q1: float, q2: float, foam: float | None = None,
                max_strain: float | None = None, moving_only: bool = False) -> list[Part]:
    """The rigid parts at pose ``(q1, q2)`` (deg) as coal shapes in H (mm); module docstring.

    ``moving_only``: only the parts that move with the joints (the closing path's). The
    shapes depend on the design, the foam and ``max_strain`` only (:func:`_part_shapes`,
    built once); a pose costs the forward kinematics and the placements.
    """
    import pinocchio as pin

    from cagegrasp.kinematics.hand_model import hand_model
    hm = hand_model(design)
    foam = float(design.foam if foam is None else foam)
    s = float(design.max_strain if max_strain is None else max_strain)
    q = hm.configuration(q1 * DEG, q2 * DEG)
    gdata = pin.GeometryData(hm.geom_model)
    pin.framesForwardKinematics(hm.model, hm.data, q)
    pin.updateGeometryPlacements(hm.model, hm.data, hm.geom_model, gdata, q)
    parts = []
    for k, name, shape, moving, radius in _part_shapes(design, foam, s):
        if moving_only and not moving:
            continue
        M = gdata.oMg[k]
        parts.append(_part(name, shape, np.array(M.rotation), np.array(M.translation) * M_TO_MM,
                           moving, radius))
    return parts


@functools.lru_cache(maxsize=64)
def _part_shapes(design: HandDesign, foam: float, s: float) -> tuple:
    """``(geometry index, name, coal shape, moving, bounding radius)`` of each rigid part (mm)."""
    import coal

    from cagegrasp.kinematics.hand_model import hand_model
    hm = hand_model(design)
    half_t = design.link_thickness / 2.0
    r_eff = half_t + (1.0 - s) * foam
    out = []
    for k, obj in enumerate(hm.geom_model.geometryObjects):
        frame = hm.model.frames[obj.parentFrame].name
        g = obj.geometry
        if frame == "palm":
            r, hl = g.radius * M_TO_MM, g.halfLength * M_TO_MM
            out.append((k, "the palm", coal.Cylinder(r, 2 * hl), False, math.hypot(r, hl)))
            continue
        finger, link = int(frame[1]), int(frame[-1])
        order = int(obj.name.rsplit("_", 1)[1])
        where = f"finger {finger}'s {LINK_NAMES[link]}"
        if order == 0:
            half = np.array(g.halfSide) * M_TO_MM
            out.append((k, where, coal.Box(*(2 * half)), link > 0, float(np.linalg.norm(half))))
        elif order == 1:
            if r_eff > half_t + LENGTH_EPS:
                hl = g.halfLength * M_TO_MM
                out.append((k, f"the incompressible foam core of {where}",
                            coal.Cylinder(r_eff, 2 * hl), link > 0, math.hypot(r_eff, hl)))
        else:
            r, hl = g.radius * M_TO_MM, g.halfLength * M_TO_MM
            out.append((k, f"finger {finger}'s knuckle {link}", coal.Cylinder(r, 2 * hl), True,
                        math.hypot(r, hl)))
    return tuple(out)


def motion_bound(design: HandDesign, foam: float, max_strain: float,
                 q_from: tuple[float, float], q_to: tuple[float, float]) -> float:
    """``V`` (mm per unit of the path parameter): no part point moves faster (module docstring)."""
    l0, l1, l2 = design.link_lengths
    # a part's largest distance from its link's axis: the effective cylinder (>= thickness/2,
    # the cuboid's and the knuckle's)
    r_part = design.link_thickness / 2.0 + (1.0 - max_strain) * foam
    d1, d2 = abs(q_to[0] - q_from[0]) * DEG, abs(q_to[1] - q_from[1]) * DEG
    return d1 * (l1 + l2 + r_part) + d2 * (l2 + r_part)


# ----------------------------------------------------------------- the object in coal
class ObjectGeometry:
    """The object as coal geometry in its own frame (module docstring), built once.

    ``shapes`` are solids (a primitive, a convex hull, or the hulls of the object's
    ``pieces``) unless ``bvh`` is set: then the one shape is the surface of a
    non-convex mesh and containment is tested separately.
    """

    def __init__(self, obj: ObjectModel):
        import coal
        self.obj = obj
        self.bvh = False
        self.v = self.f = None
        if obj.is_primitive:
            shapes = [_primitive(obj.shape, obj.params, (0.0, 0.0, 0.0))]
        else:
            mesh = obj.trimesh()
            self.v, self.f = np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)
            if mesh.is_convex:
                shapes = [_hull(np.asarray(mesh.convex_hull.vertices))]
            elif obj.pieces:
                shapes = [_primitive(pc.shape, pc.params, pc.center) if isinstance(pc, PrimitivePiece)
                          else _hull(pc) for pc in obj.pieces]
            else:
                bvh = coal.BVHModelOBBRSS()
                bvh.beginModel(len(self.f), len(self.v))
                bvh.addVertices(self.v)
                bvh.addTriangles(self.f.astype(np.int32))
                bvh.endModel()
                shapes, self.bvh = [_Shape(bvh, None, None, None)], True
        self.shapes = shapes
        self.lo, self.hi = self._aabb()
        if self.bvh:
            shapes[0] = _Shape(shapes[0].shape, None, 0.5 * (self.lo + self.hi),
                               0.5 * float(np.linalg.norm(self.hi - self.lo)))
        self.centers = np.array([sh.center for sh in shapes])
        self.radii = np.array([sh.radius for sh in shapes])
        self._req = coal.DistanceRequest()   # read only

    def _aabb(self):
        if self.v is not None:
            return self.v.min(axis=0), self.v.max(axis=0)
        m = self.obj.trimesh()
        pad = MESH_BOUNDS_PAD * float(np.abs(m.bounds).max())  # the meshed primitive is inscribed
        return m.bounds[0] - pad, m.bounds[1] + pad

    def contacts(self, T: np.ndarray, parts: list[Part], stop_below: float = -math.inf) -> Contact:
        """The smallest signed distance (mm) between the object at ``T`` and ``parts``.

        Parts are visited by the lower bound ``|c_part - c_object| - r_part - r_object``
        of their distance; the visit stops once that bound reaches the smallest distance
        found (every part left is at least as far). With ``stop_below``, the visit also
        stops as soon as a distance below it is found: the answer is then only an upper
        bound of the clearance, below ``stop_below`` (the search's screening).
        """
        import coal
        res = coal.DistanceResult()      # per call: the geometry is shared by every thread
        R, t = T[:3, :3], T[:3, 3]
        pc = self.centers @ R.T + t
        pp, pr = _part_arrays(parts)
        lb = (np.linalg.norm(pp[:, None, :] - pc[None], axis=2) - pr[:, None] - self.radii[None])
        best = (math.inf, "", (0.0, 0.0, 0.0))
        inside_check = []
        tfs = {}
        n_sh = len(self.shapes)
        for flat in np.argsort(lb, axis=None):
            i, j = divmod(int(flat), n_sh)
            if lb[i, j] >= best[0] and not self.bvh:
                break
            part, sh = parts[i], self.shapes[j]
            if j not in tfs:
                tfs[j] = _coal_transform(R @ sh.R, R @ sh.p + t) if sh.R is not None else \
                    _coal_transform(R, t)
            res.clear()
            d = coal.distance(sh.shape, tfs[j], part.shape, part.tf, self._req,
                              res) - COAL_DISTANCE_TOL
            if self.bvh and d > 0.0:
                c = R.T @ (part.p - t)                       # the part's centre, object frame
                if np.all(c >= self.lo) and np.all(c <= self.hi):
                    inside_check.append((part, c, d))
            if d < best[0]:
                pt = R.T @ (np.asarray(res.getNearestPoint1()) - t)
                best = (float(d), part.name, tuple(float(x) for x in pt))
                if best[0] < stop_below and not self.bvh:
                    break
        if inside_check:
            from cagegrasp.design.objects.inscribed import winding_number
            w = winding_number(np.array([c for _, c, _ in inside_check]), self.v, self.f)
            for (part, c, d), wi in zip(inside_check, w):
                if wi > 0.5 and -d < best[0]:
                    best = (-float(d), part.name + " (wholly inside the object)",
                            tuple(float(x) for x in c))
        return Contact(*best)


@dataclass(frozen=True)
class _Shape:
    """A convex coal shape placed in the object frame (``R``, ``p``; ``None``: the identity),
    with a ball (``center``, ``radius``) that holds it."""

    shape: object
    R: np.ndarray | None
    center: np.ndarray
    radius: float

    @property
    def p(self):
        return self.center if self.R is not None else np.zeros(3)


def _primitive(shape: str, p: tuple, center) -> _Shape:
    import coal
    c = np.asarray(center, float)
    if shape == "sphere":
        g, r = coal.Sphere(p[0]), p[0]
    elif shape == "box":
        g, r = coal.Box(*p), 0.5 * float(np.linalg.norm(p))
    elif shape == "cylinder":
        g, r = coal.Cylinder(p[0], p[1]), math.hypot(p[0], p[1] / 2)
    elif shape == "capsule":
        g, r = coal.Capsule(p[0], p[1]), p[0] + p[1] / 2
    elif shape == "ellipsoid":
        g, r = coal.Ellipsoid(*p), max(p)
    else:
        raise ValueError(shape)
    return _Shape(g, np.eye(3), c, float(r))


def _hull(points: np.ndarray) -> _Shape:
    import coal
    points = np.asarray(points, float)
    pts = coal.StdVec_Vec3s()
    for x in points:
        pts.append(x)
    lo, hi = points.min(axis=0), points.max(axis=0)
    c = 0.5 * (lo + hi)
    return _Shape(coal.Convex.convexHull(pts, False, ""), None, c,
                  float(np.linalg.norm(points - c, axis=1).max()))


_ARRAYS: dict = {}


def _part_arrays(parts: list[Part]) -> tuple[np.ndarray, np.ndarray]:
    """Centres (P, 3) and radii (P,) of the parts' bounding balls (cached per parts list)."""
    hit = _ARRAYS.get(id(parts))
    if hit is not None and hit[0] is parts:
        return hit[1], hit[2]
    out = (np.array([p.p for p in parts]), np.array([p.radius for p in parts]))
    if len(_ARRAYS) > 512:
        _ARRAYS.clear()
    _ARRAYS[id(parts)] = (parts, *out)
    return out


_GEOMETRY: dict = {}


def object_geometry(obj: ObjectModel) -> ObjectGeometry:
    """The :class:`ObjectGeometry` of an object, cached by identity (the last 32)."""
    key = id(obj)
    hit = _GEOMETRY.get(key)
    if hit is not None and hit[0] is obj:
        return hit[1]
    geo = ObjectGeometry(obj)
    if len(_GEOMETRY) >= 32:
        _GEOMETRY.pop(next(iter(_GEOMETRY)))
    _GEOMETRY[key] = (obj, geo)
    return geo


# ----------------------------------------------------------------- fit, closing
def fit(design: HandDesign, obj: ObjectModel, T_hand_object: np.ndarray, q1: float, q2: float,
        foam: float | None = None, max_strain: float | None = None) -> Contact:
    """The object's smallest signed distance (mm) to the rigid parts at pose ``(q1, q2)`` (deg)."""
    return object_geometry(obj).contacts(T_hand_object, _parts(design, q1, q2, foam, max_strain))


@functools.lru_cache(maxsize=256)
def _parts_cached(design, q1, q2, foam, max_strain):
    return rigid_parts(design, q1, q2, foam, max_strain)


def _parts(design, q1, q2, foam, max_strain):
    foam = design.foam if foam is None else float(foam)
    s = design.max_strain if max_strain is None else float(max_strain)
    return _parts_cached(design, float(q1), float(q2), foam, s)


def open_pose(design: HandDesign) -> tuple[float, float]:
    """The pose the fingers close from: the lower joint limits (deg), as the physics check."""
    return design.q1_limits[0], design.q2_limits[0]


def closing_clearance(design: HandDesign, obj: ObjectModel, T_hand_object: np.ndarray,
                      q1: float, q2: float, foam: float | None = None,
                      max_strain: float | None = None) -> Contact:
    """A lower bound (mm) of the clearance along the closing path (module docstring).

    Returns the :class:`Contact` whose ``clearance`` is that bound; a contact (a
    clearance at or below :data:`CLOSING_MIN`) is returned with the part and a
    clearance ``<= CLOSING_MIN``.
    """
    foam = design.foam if foam is None else float(foam)
    s_max = design.max_strain if max_strain is None else float(max_strain)
    geo = object_geometry(obj)
    qo = open_pose(design)
    V = motion_bound(design, foam, s_max, qo, (q1, q2))
    fixed = [p for p in _parts(design, q1, q2, foam, s_max) if not p.moving]
    fixed_c = geo.contacts(T_hand_object, fixed) if fixed else Contact(math.inf, "", (0, 0, 0))

    def at(s):
        qa = (qo[0] + s * (q1 - qo[0]), qo[1] + s * (q2 - qo[1]))
        parts = rigid_parts(design, qa[0], qa[1], foam, s_max, moving_only=True)
        return geo.contacts(T_hand_object, parts)

    s, c = 0.0, at(0.0)
    lower = Contact(c.clearance, c.part, c.point_object)
    while True:
        if c.clearance <= CLOSING_MIN:
            return Contact(c.clearance, c.part + f" on the closing path at s = {s:.3f}",
                           c.point_object)
        if s >= 1.0 or V == 0.0:
            break
        step = min(1.0 - s, c.clearance / (2.0 * V))
        s_next = min(1.0, s + step)
        c_next = at(s_next)
        bound = 0.5 * (c.clearance + c_next.clearance - V * (s_next - s))
        if bound < lower.clearance:
            lower = Contact(bound, c_next.part if c_next.clearance < c.clearance else c.part,
                            c_next.point_object)
        s, c = s_next, c_next
    return lower if lower.clearance <= fixed_c.clearance else fixed_c


# ----------------------------------------------------------------- the search
def sphere_heights(design: HandDesign, radius: float, q1: float, q2: float,
                   foam: float | None = None, max_strain: float | None = None,
                   step: float = 1.0) -> tuple[float, float, float] | None:
    """``(z_best, z_lo, z_hi)`` (mm): the on-axis heights where the ball of ``radius`` clears the
    rigid parts (effective bodies and palm), the stretch holding the best height; ``None`` if none.
    """
    import coal

    from cagegrasp.kinematics.quantities import pose_quantities
    qq = pose_quantities(design, q1, q2, foam, max_strain)
    parts = _parts(design, q1, q2, foam, max_strain)
    ball = coal.Sphere(1e-9)  # tol-ok: a point probe (coal needs a shape), radius below rounding
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    zs = np.arange(0.0, qq.h_open + GRID_END_EPS, step)
    c = np.empty(len(zs))
    for k, z in enumerate(zs):
        Tb = _coal_transform(np.eye(3), (0.0, 0.0, z))
        c[k] = min(coal.distance(ball, Tb, p.shape, p.tf, req, res)
                   for p in parts) - COAL_DISTANCE_TOL
    k = int(np.argmax(c))
    if c[k] < radius:
        return None
    lo = k
    while lo > 0 and c[lo - 1] >= radius:
        lo -= 1
    hi = k
    while hi < len(zs) - 1 and c[hi + 1] >= radius:
        hi += 1
    return float(zs[k]), float(zs[lo]), float(zs[hi])


def orientation_grid(obj: ObjectModel) -> list[tuple[float, float, float]]:
    """ZYZ angles (deg) covering the orientations modulo the hand's three-fold symmetry,
    reduced by the object's own symmetry (a sphere: one; a cylinder or capsule: no spin)."""
    if obj.shape == "sphere":
        return [(0.0, 0.0, 0.0)]
    axial = obj.shape in ("cylinder", "capsule")
    psi_max = 360.0 if obj.shape == "mesh" else 180.0
    out = []
    thetas = np.arange(0.0, 180.0 + GRID_END_EPS, THETA_STEP)
    if obj.shape in ("box", "ellipsoid", "cylinder", "capsule"):
        thetas = thetas[thetas <= 90.0 + GRID_END_EPS]  # centrally symmetric: theta ~ 180 - theta
    for theta in thetas:
        pole = theta < GRID_END_EPS or theta > 180.0 - GRID_END_EPS
        phis = [0.0] if pole else list(np.arange(0.0, 120.0 - GRID_END_EPS, PHI_STEP))
        psis = [0.0] if axial else list(np.arange(0.0, psi_max - GRID_END_EPS, PSI_STEP))
        if pole and not axial:
            psis = list(np.arange(0.0, 120.0 - GRID_END_EPS, PSI_STEP / 2))  # phi + psi mod 120
        for phi in phis:
            for psi in psis:
                out.append((float(phi), float(theta), float(psi)))
    return out


def ridge_offsets(obj: ObjectModel, radius: float) -> list[np.ndarray]:
    """Offsets (object frame, mm) of the sphere centre that keep a ball of ``radius`` inside a
    primitive: 0 and the ends of the segment of such centres along each axis where it has one
    (a box's slack ``p_i / 2 - radius``, a cylinder's ``H / 2 - radius``, a capsule's ``H / 2``)."""
    out = [np.zeros(3)]
    slack = np.zeros(3)
    if obj.shape == "box":
        slack = np.asarray(obj.params) / 2.0 - radius
    elif obj.shape == "cylinder":
        slack[2] = obj.params[1] / 2.0 - radius
    elif obj.shape == "capsule":
        slack[2] = obj.params[1] / 2.0 + obj.params[0] - radius
    for i in range(3):
        if slack[i] > ROOM_EPS:
            for sgn in (1.0, -1.0):
                e = np.zeros(3)
                e[i] = sgn * slack[i]
                out.append(e)
    return out


def _T(angles, z, center):
    R = euler_zyz(*angles)
    return transform(R, np.array([0.0, 0.0, z]) - R @ np.asarray(center, float))


def search_placement(design: HandDesign, obj: ObjectModel, inscribed: Inscribed,
                     q1: float, q2: float, foam: float | None = None,
                     max_strain: float | None = None, spheres: tuple[Sphere, ...] | None = None,
                     refine: bool = True) -> Placement | NoPlacement:
    """The placement with the largest clearance at pose ``(q1, q2)`` (module docstring)."""
    geo = object_geometry(obj)
    parts = _parts(design, q1, q2, foam, max_strain)
    spheres = inscribed.spheres[:1] if spheres is None else spheres
    grid = orientation_grid(obj)
    worst: NoPlacement | None = None
    candidates = []
    top: list[float] = []
    for sph in spheres:
        hz = sphere_heights(design, max(sph.certain, ROOM_EPS), q1, q2, foam, max_strain)
        if hz is None:
            nb = NoPlacement(f"the {obj.name}'s inscribed sphere (radius {sph.certain:.3f} mm) "
                             f"does not fit on the hand axis at pose q1 = {q1:g} deg, q2 = {q2:g} deg",
                             -math.inf, "the cage")
            worst = worst or nb
            continue
        z0, zlo, zhi = hz
        offsets = ridge_offsets(obj, sph.certain) if obj.is_primitive else [np.zeros(3)]
        heights = sorted({z0, 0.5 * (zlo + z0), 0.5 * (z0 + zhi)})
        for off in offsets:
            centre = np.asarray(sph.center) + off
            for z in heights:
                for ang in grid:
                    # screening: a candidate that cannot enter the best SCREEN_KEEP stops early
                    c = geo.contacts(_T(ang, z, centre), parts, stop_below=_kth(top))
                    candidates.append((c.clearance, ang, z, centre, (zlo, zhi), c, sph))
                    _push(top, c.clearance)
    if not candidates:
        return worst
    candidates.sort(key=lambda x: -x[0])
    if refine:
        refined = [_pattern_search(geo, parts, *cand) for cand in candidates[:3]]
        candidates = sorted(refined + candidates[3:], key=lambda x: -x[0])
    best_fail = candidates[0]
    checks = 0
    found = []
    for cl, ang, z, centre, zr, c, sph in candidates:
        if cl <= 0.0 or checks >= MAX_CLOSING_CHECKS:
            break
        T = _T(ang, z, centre)
        c = geo.contacts(T, parts)                     # exact (the screening may have stopped)
        cl = c.clearance
        if cl <= 0.0:
            continue
        cc = closing_clearance(design, obj, T, q1, q2, foam, max_strain)
        checks += 1
        if cc.clearance > CLOSING_MIN:
            found.append(Placement(T, cl, cc.clearance, c.part if cl <= cc.clearance else cc.part,
                                   sph, z, (q1, q2)))
            if len(found) >= 2:
                break
        elif checks == 1:
            best_fail = (cc.clearance, ang, z, centre, zr, cc, sph)
    if found:
        return max(found, key=lambda p: p.clearance)
    cl, ang, z, centre, zr, c, sph = best_fail
    feature = _feature(obj, c.point_object)
    verb = "hits" if cl <= 0 else "comes within {:.3f} mm of".format(cl)
    return NoPlacement(f"the {obj.name}'s {feature} {verb} {c.part} at pose q1 = {q1:g} deg, "
                       f"q2 = {q2:g} deg (best of {len(candidates)} orientations, clearance "
                       f"{cl:.3f} mm)", cl, c.part, _T(ang, z, centre))


#: Candidates kept exact by the screening of the orientation grid.
SCREEN_KEEP = 8


def _kth(top: list[float]) -> float:
    """The SCREEN_KEEP-th best clearance so far (``-inf`` until there are that many)."""
    return top[0] if len(top) >= SCREEN_KEEP else -math.inf


def _push(top: list[float], value: float) -> None:
    import heapq
    if len(top) < SCREEN_KEEP:
        heapq.heappush(top, value)
    elif value > top[0]:
        heapq.heapreplace(top, value)


def _pattern_search(geo, parts, cl, ang, z, centre, zr, c, sph):
    zlo, zhi = zr
    steps = np.array([PHI_STEP / 2, THETA_STEP / 2, PSI_STEP / 2, Z_STEP])
    x = np.array([*ang, z])
    best = (cl, c)
    for _ in range(4):
        improved = True
        while improved:
            improved = False
            for i in range(4):
                for sgn in (1.0, -1.0):
                    y = x.copy()
                    y[i] += sgn * steps[i]
                    if i == 3 and not (zlo <= y[3] <= zhi):
                        continue
                    cy = geo.contacts(_T(y[:3], y[3], centre), parts)
                    if cy.clearance > best[0] + LENGTH_EPS:
                        x, best, improved = y, (cy.clearance, cy), True
        steps /= 2.0
    return (best[0], tuple(float(a) for a in x[:3]), float(x[3]), centre, zr, best[1], sph)


def _feature(obj: ObjectModel, p) -> str:
    """``corner``, ``edge`` or ``face`` of a box at the object point ``p``; ``surface`` otherwise."""
    if obj.shape != "box":
        return "surface"
    half = np.asarray(obj.params) / 2.0
    near = np.sum(np.abs(np.abs(np.asarray(p)) - half) < FEATURE_REL * max(half) + ROOM_EPS)
    return {3: "corner", 2: "edge"}.get(int(near), "face")
