"""Bundled objects, generated in code (no data is downloaded): docs/objects.md section 1.

Sized for hands like the bundled ``maeda2012`` (a caged ball of about 40-48 mm):

* ``can``: a food tin, the cylinder ``R = 42``, ``H = 100`` (axis z);
* ``box``: a carton ``100 x 90 x 88`` (x, y, z);
* ``bottle``: a solid of revolution about z: a body of radius 44 (height 130), a
  shoulder, a neck of radius 14 (height 40); non-convex (the neck);
* ``mug``: a cylinder of radius 43, height 95 (axis z) united with a torus handle in
  the x-z plane (major radius 28, tube 7, centre at x = 53); non-convex (the hole);
* ``dumbbell``: two balls of radius 43, centres at z = +-65, joined by a bar of
  radius 12; non-convex, two inscribed-sphere maxima.

The union of the mug is computed by manifold3d (trimesh's boolean engine), which
returns a closed manifold.
"""

from __future__ import annotations

import functools

import numpy as np

from cagegrasp.design.objects.model import ObjectModel

BUNDLED = ("can", "box", "bottle", "mug", "dumbbell")


def bundled(name: str) -> ObjectModel:
    """The bundled object ``name`` (:data:`BUNDLED`)."""
    return _bundled(name)


@functools.lru_cache(maxsize=None)
def _bundled(name: str) -> ObjectModel:
    from cagegrasp.design.objects.spec import mesh_object
    if name == "can":
        return ObjectModel("can", "cylinder", (42.0, 100.0), source="can")
    if name == "box":
        return ObjectModel("box", "box", (100.0, 90.0, 88.0), source="box")
    if name == "bottle":
        return mesh_object(*_revolve(_bottle_profile()), name="bottle")
    if name == "dumbbell":
        return mesh_object(*_revolve(_dumbbell_profile()), name="dumbbell")
    if name == "mug":
        return mesh_object(*_mug(), name="mug")
    raise KeyError(name)


def _revolve(profile: np.ndarray, sections: int = 64):
    import trimesh
    m = trimesh.creation.revolve(profile, sections=sections)
    return np.asarray(m.vertices), np.asarray(m.faces)


def _bottle_profile() -> np.ndarray:
    """(r, z) from the bottom centre to the top centre (mm), the bottle centred at z = 0."""
    t = np.linspace(0.0, np.pi / 2, 12)
    shoulder = np.column_stack([14.0 + 30.0 * np.cos(t), 130.0 + 30.0 * np.sin(t)])
    pts = np.vstack([[0.0, 0.0], [44.0, 0.0], [44.0, 130.0], shoulder[1:-1],
                     [14.0, 160.0], [14.0, 200.0], [0.0, 200.0]])
    pts[:, 1] -= 100.0
    return pts


def _dumbbell_profile() -> np.ndarray:
    """(r, z) of two balls of radius 43 at z = +-65 joined by a bar of radius 12 (mm)."""
    R, c, rb = 43.0, 65.0, 12.0
    a_join = np.pi - np.arcsin(rb / R)           # the polar angle where the bar meets a ball
    a = np.linspace(0.0, a_join, 40)
    up_bottom = np.column_stack([R * np.sin(a), -c - R * np.cos(a)])   # bottom pole to the bar
    down_top = up_bottom[::-1] * np.array([1.0, -1.0])                 # the bar to the top pole
    return np.vstack([up_bottom, down_top])


def _mug():
    import trimesh
    body = trimesh.creation.cylinder(radius=43.0, height=95.0, sections=64)
    handle = trimesh.creation.torus(major_radius=28.0, minor_radius=7.0,
                                    major_sections=48, minor_sections=16)
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    handle.apply_translation([53.0, 0.0, 0.0])
    mug = trimesh.boolean.union([body, handle], engine="manifold")
    return np.asarray(mug.vertices), np.asarray(mug.faces)
