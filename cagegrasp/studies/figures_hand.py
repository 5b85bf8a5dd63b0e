"""A 3-D view of the hand for print (matplotlib mplot3d, Agg; PNG, SVG, PDF).

The figure draws the same meshes as the interactive view
(:func:`cagegrasp.studies.view.hand_items`: the exact check's bodies from Pinocchio
forward kinematics, the ball at ``(0, 0, z_fit)``, the axis marks). mplot3d
paints polygons far to near by the depth of their centres (the painter's
algorithm); that order is right for polygons small against the gaps between
the bodies, so every face is cut into triangles no longer than ``max_edge``
(trimesh's ``subdivide_to_size``), and the faces of opaque bodies that look
away from the viewer are dropped (a closed body's back faces are hidden by its
front). Lengths in mm.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.patches import Patch
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from cagegrasp.design.hand import HandDesign
from cagegrasp.kinematics.quantities import pose_quantities, validate_range
from cagegrasp.studies.figures import FONT, new_figure
from cagegrasp.units import DEG

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d import Axes3D

    from cagegrasp.design.objects.model import ObjectModel
    from cagegrasp.studies.view_scene import SceneItem

LIGHT = np.array([-0.4, -0.6, 0.7]) / np.linalg.norm([-0.4, -0.6, 0.7])
MAX_EDGE = 12.0  #: mm, the longest triangle edge drawn


def view_direction(elev: float, azim: float) -> np.ndarray:
    """The unit vector from the scene towards mplot3d's eye at ``elev``, ``azim`` (deg)."""
    e, a = elev * DEG, azim * DEG
    return np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])


def _inside(points: np.ndarray, mesh, eps: float = 1e-3) -> np.ndarray:  # tol-ok: a figure's shading only
    """Whether each point lies inside a convex mesh (below every face plane by ``eps`` mm)."""
    n = mesh.face_normals
    d = np.einsum("ij,ij->i", n, mesh.triangles[:, 0])
    return np.all(points @ n.T - d < -eps, axis=1)


def scene_triangles(items: Sequence[SceneItem], eye: np.ndarray,
                    max_edge: float = MAX_EDGE) -> tuple[np.ndarray, np.ndarray]:
    """``(triangles (n, 3, 3), RGBA (n, 4))`` of the scene's meshes in the hand frame (mm).

    Faces subdivided to ``max_edge``; the back faces of opaque meshes dropped, and
    so are the triangles of an opaque mesh whose centre lies inside another opaque
    convex mesh (hidden: e.g. a knuckle's end face inside its link); shaded by the
    light :data:`LIGHT` (0.55 to 1.0 of the colour).
    """
    import trimesh
    from trimesh.remesh import subdivide_to_size

    placed_meshes = []
    for item in items:
        g = item.geometry
        if not isinstance(g, trimesh.Trimesh) or item.colour is None or len(g.faces) == 0:
            continue
        m = g.copy()
        m.apply_transform(item.transform)
        placed_meshes.append((m, np.asarray(item.colour, float)))
    solids = [m for m, c in placed_meshes if c[3] >= 1.0 and m.is_convex]
    tris, cols = [], []
    for m, rgba in placed_meshes:
        v, f = subdivide_to_size(m.vertices, m.faces, max_edge, max_iter=12)
        t = v[f]
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)  # tol-ok: division guard
        if rgba[3] >= 1.0:
            keep = n @ eye > 0.0
            centres = t.mean(axis=1)
            for other in solids:
                if other is not m:
                    keep &= ~_inside(centres, other)
            t, n = t[keep], n[keep]
        k = 0.55 + 0.45 * np.abs(n @ LIGHT)
        c = np.empty((len(t), 4))
        c[:, :3] = np.clip(rgba[:3] * k[:, None], 0, 1)
        c[:, 3] = rgba[3]
        tris.append(t)
        cols.append(c)
    return np.concatenate(tris), np.concatenate(cols)


def hand_figure(design: HandDesign, q1: float, q2: float, *, radius: float | None = None,
                r_min: float | None = None, r_max: float | None = None, foam: float | None = None,
                max_strain: float | None = None, elev: float = 22.0, azim: float = -62.0,
                max_edge: float = MAX_EDGE) -> Figure:
    """The hand in 3-D at a pose: palm, cuboid links, knuckles, soft cylinders, object.

    Args:
        design: the hand.
        q1, q2: the pose (deg).
        radius / r_min, r_max: the object (mm); the largest sphere is drawn at
            the fit sphere's centre ``(0, 0, z_fit)``.
        foam, max_strain: as for :func:`cagegrasp.kinematics.quantities.pose_quantities`.
        elev, azim: the view (deg); max_edge: the longest triangle edge (mm).

    Returns:
        The Figure (one 3-D axes; soft parts in translucent orange).
    """
    from cagegrasp.studies.view import hand_items

    lo, hi = validate_range(radius, r_min, r_max)
    q = pose_quantities(design, q1, q2, foam, max_strain)
    items, markers = hand_items(design, q.q1, q.q2, q.foam, q.max_strain, hi)
    tris, cols = scene_triangles(items, view_direction(elev, azim), max_edge)
    fig = new_figure(6.0, 6.0)
    ax = fig.add_subplot(projection="3d")
    # the limits are set below from the design: no autoscaling from the faces
    edges = cols.copy()
    edges[cols[:, 3] < 1.0, 3] = 0.0  # thin edges close the seams of opaque faces only
    ax.add_collection3d(Poly3DCollection(tris, facecolors=cols, edgecolors=edges, linewidths=0.25),
                        autolim=False)
    seen, handles = set(), []
    for it in items:
        if it.label and it.label not in seen and it.colour is not None:
            seen.add(it.label)
            handles.append(Patch(fc=it.colour[:3], alpha=max(it.colour[3], 0.4), label=it.label))
    for m in markers:
        ax.text(*m.point, "  " + m.text, fontsize=FONT - 2, zorder=10)
    r_soft = design.soft_radius(q.foam)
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
    ax.legend(handles=handles, loc="upper left", fontsize=FONT - 2)
    rng = f"R = {hi:g} mm" if lo == hi else f"R = {lo:g} to {hi:g} mm"
    ax.set_title(f"{design.name} at q1 = {q.q1:g}\u00b0, q2 = {q.q2:g}\u00b0 ({rng})",
                 fontsize=FONT + 1)
    return fig


def draw_object(ax: Axes3D, obj: ObjectModel, T_hand_object: np.ndarray, colour: str = "tab:orange",
                alpha: float = 0.45) -> None:
    """Draw an object's surface (``ObjectModel.trimesh()``, mm) at its placement on a 3-D axis."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    mesh = obj.trimesh()
    v = np.asarray(mesh.vertices, float) @ T_hand_object[:3, :3].T + T_hand_object[:3, 3]
    tris = v[np.asarray(mesh.faces)]
    ax.add_collection3d(Poly3DCollection(tris, facecolor=colour, edgecolor="none", alpha=alpha))
