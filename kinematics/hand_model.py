"""The hand as a Pinocchio model, and its parts in a finger's flexion plane.

:func:`hand_model` builds (once per design, cached) the Pinocchio ``Model`` and
collision ``GeometryModel`` from the generated URDF. :meth:`HandModel.parts`
runs Pinocchio forward kinematics and turns the world placements of finger 0's
geometry objects (boxes, knuckle cylinders, soft cylinders) and their
dimensions into the flexion-plane rectangles and discs of
:mod:`cagegrasp.kinematics.geometry`. :meth:`HandModel.symbolic_parts` does the
same on CasADi placements from :mod:`cagegrasp.kinematics.symbolic`, through
the same projection code (:func:`project_parts`).

Units: Pinocchio works in metres and radians; :func:`project_parts` returns
millimetres, and joint angles enter here in radians. The CLI and the public
API convert degrees at their own boundary (:mod:`cagegrasp.kinematics.quantities`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Sequence

import casadi as ca
import numpy as np
import pinocchio as pin

from cagegrasp.design.hand import HandDesign
from cagegrasp.kinematics.geometry import Disc, Rect
from cagegrasp.kinematics.urdf import N_FINGERS, hand_urdf, joint_name
from cagegrasp.units import M_TO_MM


@dataclass(frozen=True)
class GeomRef:
    """One collision object of finger 0: its parent joint, placement and size (m)."""

    role: str            # "link0".."link2", "knuckle1", "knuckle2", "soft0".."soft2"
    parent_joint: int
    placement: pin.SE3   # relative to the parent joint
    half_along: float    # half length along the object's local z (box: hz; cylinder: halfLength)
    half_across: float   # box: half size along local x (the normal n); cylinder: radius


@dataclass(frozen=True)
class Parts:
    """Finger 0's parts in its flexion plane (mm)."""

    rigid: tuple[Rect, Rect, Rect]
    knuckles: tuple[Disc, Disc]
    soft_axes: tuple[Rect, Rect, Rect]  # the soft cylinders (half thickness to be set)

    def soft(self, r_soft: float) -> tuple[Rect, ...]:
        """The soft rectangles with half thickness ``r_soft`` (mm)."""
        return tuple(r.with_half_thickness(r_soft) for r in self.soft_axes)

    def effective(self, r_eff: float) -> tuple[Rect, ...]:
        """The effective rigid bodies: cuboid united with the cylinder of radius ``r_eff``.

        In the flexion plane both are rectangles about the same axis, so their
        union is the rectangle of half thickness ``max(thickness/2, r_eff)``.
        """
        out = []
        for box, cyl in zip(self.rigid, self.soft_axes):
            out.append(cyl.with_half_thickness(_fmax(box.ht, r_eff)))
        return tuple(out)


def _fmax(a, b):
    """Elementwise max on the numeric (numpy) or the symbolic (CasADi) path."""
    if isinstance(a, (ca.SX, ca.MX)) or isinstance(b, (ca.SX, ca.MX)):
        return ca.fmax(a, b)
    return np.maximum(a, b)


class HandModel:
    """Pinocchio model, data and collision geometry of one design (cached per design)."""

    def __init__(self, design: HandDesign):
        self.design = design
        self.urdf = hand_urdf(design)
        self.model = pin.buildModelFromXML(self.urdf)
        self.geom_model = pin.buildGeomFromUrdfString(
            self.model, self.urdf, pin.GeometryType.COLLISION)
        self.data = self.model.createData()
        # index of (q1, q2) of each finger in the configuration vector
        self.q_index = []
        for i in range(N_FINGERS):
            idx = [self.model.idx_qs[self.model.getJointId(joint_name(i, k))] for k in (1, 2)]
            self.q_index.append(idx)
        self.refs = self._finger0_refs()

    def _finger0_refs(self) -> tuple[GeomRef, ...]:
        # Pinocchio names collision objects "<link>_<k>" in file order: the box,
        # the soft cylinder, then (links 1, 2) the knuckle; see urdf.hand_urdf.
        roles = {}
        for obj in self.geom_model.geometryObjects:
            frame = self.model.frames[obj.parentFrame].name
            if not frame.startswith("f0_link"):
                continue
            k = int(frame[-1])
            order = int(obj.name.rsplit("_", 1)[1])
            g = obj.geometry
            if order == 0:
                role, along, across = f"link{k}", g.halfSide[2], g.halfSide[0]
            elif order == 1:
                role, along, across = f"soft{k}", g.halfLength, g.radius
            else:
                role, along, across = f"knuckle{k}", g.halfLength, g.radius
            roles[role] = GeomRef(role, obj.parentJoint, pin.SE3(obj.placement), along, across)
        wanted = ("link0", "link1", "link2", "knuckle1", "knuckle2", "soft0", "soft1", "soft2")
        return tuple(roles[r] for r in wanted)

    def configuration(self, q1: float, q2: float) -> np.ndarray:
        """The full configuration (rad) with every finger at ``(q1, q2)``."""
        q = pin.neutral(self.model)
        for i1, i2 in self.q_index:
            q[i1], q[i2] = q1, q2
        return q

    def placements(self, q1: float | np.ndarray, q2: float | np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """World placements of finger 0's objects, batched: ``R (3, 3, N)``, ``p (3, N)`` (m).

        Pinocchio computes the joint placements ``oMi`` pose by pose; the objects'
        placements ``oMg = oMi[parent] * placement`` are then composed for all poses
        at once with numpy.
        """
        q1 = np.atleast_1d(np.asarray(q1, dtype=float))
        q2 = np.atleast_1d(np.asarray(q2, dtype=float))
        q1, q2 = np.broadcast_arrays(q1, q2)
        q1, q2 = q1.ravel(), q2.ravel()
        n = q1.size
        joints = sorted({ref.parent_joint for ref in self.refs})
        Rj = {j: np.empty((n, 3, 3)) for j in joints}
        pj = {j: np.empty((n, 3)) for j in joints}
        q = pin.neutral(self.model)
        (i1, i2) = self.q_index[0]
        others = self.q_index[1:]
        for k in range(n):
            q[i1], q[i2] = q1[k], q2[k]
            for a, b in others:
                q[a], q[b] = q1[k], q2[k]
            pin.forwardKinematics(self.model, self.data, q)
            for j in joints:
                M = self.data.oMi[j]
                Rj[j][k] = M.rotation
                pj[j][k] = M.translation
        out = []
        for ref in self.refs:
            Rg, pg = ref.placement.rotation, ref.placement.translation
            R = np.einsum("nij,jk->ikn", Rj[ref.parent_joint], Rg)
            p = (np.einsum("nij,j->in", Rj[ref.parent_joint], pg)
                 + pj[ref.parent_joint].T)
            out.append((R, p))
        return out

    def parts(self, q1: float | np.ndarray, q2: float | np.ndarray) -> Parts:
        """Finger 0's parts (mm) at joint angles ``q1, q2`` (rad; arrays allowed)."""
        return project_parts(self.placements(q1, q2), self.refs)

    def symbolic_parts(self, q1: ca.SX, q2: ca.SX) -> Parts:
        """Finger 0's parts as CasADi expressions of ``q1, q2`` (rad)."""
        from cagegrasp.kinematics.symbolic import joint_placements_function

        fk = joint_placements_function(self.model)
        q = ca.SX.zeros(self.model.nq)
        for i1, i2 in self.q_index:
            q[i1], q[i2] = q1, q2
        joint_pl = fk(q)
        placements = []
        for ref in self.refs:
            R_j, p_j = _joint_output(joint_pl, ref.parent_joint)
            R = ca.mtimes(R_j, ca.DM(ref.placement.rotation))
            p = p_j + ca.mtimes(R_j, ca.DM(ref.placement.translation))
            placements.append((R, p))
        return project_parts(placements, self.refs)


def _joint_output(outputs, joint_id):
    """(R, p) of joint ``joint_id`` from the outputs of ``joint_placements_function``.

    That function leaves out the universe (joint 0), whose placement is the identity.
    """
    if joint_id == 0:
        return ca.DM.eye(3), ca.DM.zeros(3)
    return outputs[2 * (joint_id - 1)], outputs[2 * (joint_id - 1) + 1]


def project_parts(placements: Sequence[tuple[Any, Any]], refs: Sequence[GeomRef]) -> Parts:
    """Flexion-plane parts (mm) from world placements (m) of finger 0's objects.

    Finger 0 lies at azimuth 0, so its flexion plane is the world ``x-z`` plane:
    ``r = x``, ``z = z``. An object's local ``z`` axis is the link axis ``a`` (for
    a knuckle: the joint axis, normal to the plane), its local ``x`` the link's
    outward normal ``n``. ``R`` is indexed ``R[i, j]`` and ``p`` as ``p[i]``: for numpy
    batches of shape ``(3, 3, N)`` and ``(3, N)``, or CasADi 3x3 and 3x1 matrices.
    """
    s = M_TO_MM
    rects, discs, soft = [], [], []
    for (R, p), ref in zip(placements, refs):
        cr, cz = s * p[0], s * p[2]
        if ref.role.startswith("knuckle"):
            discs.append(Disc(cr, cz, s * ref.half_across))
            continue
        rect = Rect(cr, cz, R[0, 2], R[2, 2], R[0, 0], R[2, 0],
                    s * ref.half_along, s * ref.half_across)
        (rects if ref.role.startswith("link") else soft).append(rect)
    return Parts(tuple(rects), tuple(discs), tuple(soft))


@functools.lru_cache(maxsize=32)
def hand_model(design: HandDesign) -> HandModel:
    """The cached :class:`HandModel` of a design (designs are frozen and hashable)."""
    return HandModel(design)
