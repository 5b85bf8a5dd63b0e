"""A 3-D view of the hand with its soft parts and the object (matplotlib mplot3d, Agg).

The bodies are finger 0's flexion-plane parts from Pinocchio forward kinematics
(:func:`cagegrasp.sections.finger_parts`) placed for each finger by the hand's
symmetry (:func:`cagegrasp.sections.finger_bodies`). Lengths in mm.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.colors import to_rgba
from matplotlib.patches import Patch
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from cagegrasp.design.hand import HandDesign
from cagegrasp.units import DEG
from cagegrasp.figures import FONT, OBJECT, RIGID, SOFT, new_figure
from cagegrasp.kinematics.quantities import pose_quantities, validate_range
from cagegrasp.sections import AZIMUTHS_DEG, Body3D, finger_bodies, finger_parts



def box_faces(body: Body3D, half_thickness: float, half_width: float) -> list[np.ndarray]:
    """The six faces (each ``(4, 3)``) of a link's cuboid (mm)."""
    c, a, n, t = body.centre, body.axis, body.normal, body.tangent
    corner = lambda s, u, v: c + s * body.half_length * a + u * half_thickness * n + v * half_width * t  # noqa: E731
    faces = []
    for axis in range(3):
        for sign in (-1, 1):
            quad = []
            for p, q in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                idx = [p, q]
                idx.insert(axis, sign)
                quad.append(corner(*idx))
            faces.append(np.array(quad))
    return faces


def cylinder_faces(centre, axis, radius: float, half_length: float, n: int = 24,
                   caps: bool = True) -> list[np.ndarray]:
    """Quads of a cylinder's side (and its two caps) about ``axis`` through ``centre`` (mm)."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    ang = np.linspace(0.0, 2.0 * math.pi, n + 1)
    ring = [radius * (math.cos(t) * e1 + math.sin(t) * e2) for t in ang]
    lo, hi = centre - half_length * axis, centre + half_length * axis
    faces = [np.array([lo + ring[k], lo + ring[k + 1], hi + ring[k + 1], hi + ring[k]])
             for k in range(n)]
    if caps:
        faces += [np.array([lo + r for r in ring]), np.array([hi + r for r in ring])]
    return faces


LIGHT = np.array([-0.4, -0.6, 0.7]) / np.linalg.norm([-0.4, -0.6, 0.7])


def _light(quad: np.ndarray) -> float:
    """Brightness factor of a face lit from :data:`LIGHT` (0.55 to 1.3)."""
    n = np.cross(quad[1] - quad[0], quad[2] - quad[0])
    norm = np.linalg.norm(n)
    return 0.55 + 0.75 * abs(float(n @ LIGHT)) / norm if norm > 0 else 1.0


def sphere_faces(centre, radius: float, n: int = 24) -> list[np.ndarray]:
    """Quads of a sphere (latitude-longitude mesh) about ``centre`` (mm)."""
    th = np.linspace(0.0, math.pi, n // 2 + 1)
    ph = np.linspace(0.0, 2.0 * math.pi, n + 1)
    pt = lambda t, p: centre + radius * np.array([math.sin(t) * math.cos(p),  # noqa: E731
                                                  math.sin(t) * math.sin(p), math.cos(t)])
    return [np.array([pt(th[i], ph[j]), pt(th[i + 1], ph[j]), pt(th[i + 1], ph[j + 1]),
                      pt(th[i], ph[j + 1])]) for i in range(len(th) - 1) for j in range(n)]


def hand_figure(design: HandDesign, q1: float, q2: float, *, radius=None, r_min=None,
                r_max=None, foam: float | None = None, max_strain: float | None = None,
                elev: float = 32.0, azim: float = -58.0):
    """The hand in 3-D at a pose: palm, cuboid links, knuckles, soft cylinders, object.

    Args:
        design: the hand.
        q1, q2: the pose (deg).
        radius / r_min, r_max: the object (mm); the largest sphere is drawn at
            the fit sphere's centre ``(0, 0, z_fit)``.
        foam, max_strain: as for :func:`cagegrasp.kinematics.quantities.pose_quantities`.
        elev, azim: the view (deg).

    Returns:
        The Figure (one 3-D axes; soft parts in translucent orange).
    """
    lo, hi = validate_range(radius, r_min, r_max)
    q = pose_quantities(design, q1, q2, foam, max_strain)
    parts = finger_parts(design, q.q1, q.q2)
    fig = new_figure(6.0, 6.0)
    ax = fig.add_subplot(projection="3d")
    ht, hw = design.half_thickness, 0.5 * design.link_width
    r_soft = design.soft_radius(q.foam)
    faces, colours = [], []

    def add(quads, colour, alpha, shade=False):
        base = np.array(to_rgba(colour, alpha))
        for quad in quads:
            faces.append(quad)
            k = _light(quad) if shade else 1.0
            colours.append(np.concatenate([np.clip(base[:3] * k, 0, 1), base[3:]]))

    add(cylinder_faces(np.array([0.0, 0.0, -0.5 * design.palm_thickness]), [0, 0, 1],
                       design.palm_plate_radius, 0.5 * design.palm_thickness, 48), "#cbd5e0", 0.7,
        True)
    for phi in AZIMUTHS_DEG:
        for body in finger_bodies(parts.rigid, phi):
            add(box_faces(body, ht, hw), RIGID, 1.0, True)
        c, s = math.cos(phi * DEG), math.sin(phi * DEG)
        e_r, e_t = np.array([c, s, 0.0]), np.array([-s, c, 0.0])
        for dc in parts.knuckles:
            add(cylinder_faces(dc.cr * e_r + np.array([0, 0, dc.cz]), e_t, dc.radius, hw, 16),
                RIGID, 1.0, True)
        if q.foam > 0:
            for body in finger_bodies(parts.soft_axes, phi):
                add(cylinder_faces(body.centre, body.axis, r_soft, body.half_length, 28,
                                   caps=False), SOFT, 0.16)
    add(sphere_faces(np.array([0.0, 0.0, q.z_fit]), hi), OBJECT, 0.8)
    # the limits are set below from the design: no autoscaling from the faces (it once
    # overflowed in mplot3d during a full test run, not reproduced alone)
    ax.add_collection3d(Poly3DCollection(faces, facecolors=colours, edgecolors="none"),
                        autolim=False)
    handles = [Patch(fc=RIGID, label="rigid parts (cuboids, knuckles)"),
               Patch(fc=to_rgba(SOFT, 0.5), label=f"soft parts ({q.foam:g} mm foam)"),
               Patch(fc=OBJECT, label=f"object at z = {q.z_fit:.0f} mm")]
    ext = max(design.palm_plate_radius, design.finger_base_radius + r_soft)
    top = q.h_open + r_soft + 10.0
    ax.set_xlim(-ext, ext)
    ax.set_ylim(-ext, ext)
    ax.set_zlim(-design.palm_thickness, top)
    ax.set_box_aspect((2 * ext, 2 * ext, top + design.palm_thickness))
    ax.view_init(elev=elev, azim=azim)
    for set_label, name in ((ax.set_xlabel, "x"), (ax.set_ylabel, "y"), (ax.set_zlabel, "z")):
        set_label(f"{name} (mm)", fontsize=FONT)
    ax.tick_params(labelsize=FONT - 2)
    ax.legend(handles=handles, loc="upper left", fontsize=FONT - 1)
    rng = f"R = {hi:g} mm" if lo == hi else f"R = {lo:g} to {hi:g} mm"
    ax.set_title(f"{design.name} at q1 = {q.q1:g}\u00b0, q2 = {q.q2:g}\u00b0 ({rng})",
                 fontsize=FONT + 1)
    return fig


def draw_object(ax, obj, T_hand_object: np.ndarray, colour: str = "tab:orange",
                alpha: float = 0.45) -> None:
    """Draw an object's surface (``ObjectModel.trimesh()``, mm) at its placement on a 3-D axis."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    mesh = obj.trimesh()
    v = np.asarray(mesh.vertices, float) @ T_hand_object[:3, :3].T + T_hand_object[:3, 3]
    tris = v[np.asarray(mesh.faces)]
    ax.add_collection3d(Poly3DCollection(tris, facecolor=colour, edgecolor="none", alpha=alpha))
