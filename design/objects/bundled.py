"""Bundled objects, generated in code (no data is downloaded): docs/objects.md section 1.

Sized for hands like the bundled ``maeda2012`` (a caged ball of about 40-48 mm):

* ``can``: a food tin, the cylinder ``R = 42``, ``H = 80`` (axis z);
* ``box``: a carton ``100 x 90 x 88`` (x, y, z);
* ``bottle``: a solid of revolution about z: a body of radius 44 (height 130), a
  shoulder, a neck of radius 14 (height 40); non-convex (the neck);
* ``mug``: a cylinder of radius 43, height 80 (axis z) united with a torus handle in
  the x-z plane (major radius 28, tube 7, centre at x = 53); non-convex (the hole);
* ``dumbbell``: two balls of radius 43, centres at z = +-65, joined by a bar of
  radius 12; non-convex, two inscribed-sphere maxima.

The union of the mug is computed by manifold3d (trimesh's boolean engine), which
returns a closed manifold.
"""

from __future__ import annotations

import functools

import numpy as np

from cagegrasp.design.objects.model import ObjectModel, PrimitivePiece
from cagegrasp.tolerances import SLAB_EPS

BUNDLED = ("can", "box", "bottle", "mug", "dumbbell")


def bundled(name: str) -> ObjectModel:
    """The bundled object ``name`` (:data:`BUNDLED`)."""
    return _bundled(name)


@functools.lru_cache(maxsize=None)
def _bundled(name: str) -> ObjectModel:
    from cagegrasp.design.objects.mesh import mesh_object
    if name == "can":
        return ObjectModel("can", "cylinder", (42.0, 80.0), source="can")
    if name == "box":
        return ObjectModel("box", "box", (100.0, 90.0, 88.0), source="box")
    if name == "bottle":
        v, f = _revolve(_bottle_profile())
        return _with_pieces(mesh_object(v, f, name="bottle"), _split_z(v, [60.0]))
    if name == "dumbbell":
        v, f = _revolve(_dumbbell_profile())
        zj = 65.0 - np.sqrt(43.0 ** 2 - 12.0 ** 2)
        # the mesh is inscribed in the two balls and the bar (its vertices lie on them)
        pieces = [PrimitivePiece("sphere", (43.0,), (0.0, 0.0, -65.0)),
                  PrimitivePiece("sphere", (43.0,), (0.0, 0.0, 65.0)),
                  PrimitivePiece("cylinder", (12.0, 2 * zj), (0.0, 0.0, 0.0))]
        return _with_pieces(mesh_object(v, f, name="dumbbell"), pieces)
    if name == "mug":
        v, f, pieces = _mug()
        return _with_pieces(mesh_object(v, f, name="mug"), pieces)
    raise KeyError(name)


def _with_pieces(obj: ObjectModel, pieces) -> ObjectModel:
    return ObjectModel(obj.name, obj.shape, obj.params, obj.vertices, obj.faces, obj.source,
                       tuple(p if isinstance(p, PrimitivePiece) else np.asarray(p, float)
                             for p in pieces))


def _split_z(v: np.ndarray, cuts: list[float], eps: float = SLAB_EPS) -> list[np.ndarray]:
    """The vertices of the slabs between the heights ``cuts`` (each cut is a ring of vertices of a
    solid of revolution, shared by the two slabs): each slab's hull covers its part of the mesh."""
    edges = [-np.inf] + list(cuts) + [np.inf]
    return [v[(v[:, 2] >= a - eps) & (v[:, 2] <= b + eps)] for a, b in zip(edges[:-1], edges[1:])]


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


def _torus_rings(R: float, r: float, n_major: int, n_minor: int) -> np.ndarray:
    """Vertices (n_major, n_minor, 3) of a torus in the x-z plane centred at the origin."""
    u = np.linspace(0.0, 2 * np.pi, n_major, endpoint=False)[:, None]
    w = np.linspace(0.0, 2 * np.pi, n_minor, endpoint=False)[None, :]
    rad = R + r * np.cos(w)
    return np.stack([rad * np.cos(u), r * np.sin(w) + 0.0 * u, rad * np.sin(u)], axis=-1)


def _mug():
    """The mug's mesh (manifold3d union of a cylinder and a torus) and its convex pieces: the body
    and the hulls of groups of four consecutive rings of the torus (overlapping by one ring)."""
    import trimesh
    body = trimesh.creation.cylinder(radius=43.0, height=80.0, sections=64)
    nM, nm = 48, 16
    rings = _torus_rings(28.0, 7.0, nM, nm) + np.array([53.0, 0.0, 0.0])
    idx = np.arange(nM * nm).reshape(nM, nm)
    a, b = idx, np.roll(idx, -1, axis=0)
    a2, b2 = np.roll(a, -1, axis=1), np.roll(b, -1, axis=1)
    faces = np.concatenate([np.stack([a, b, b2], -1).reshape(-1, 3),
                            np.stack([a, b2, a2], -1).reshape(-1, 3)])
    handle = trimesh.Trimesh(rings.reshape(-1, 3), faces, process=True)
    if handle.volume < 0:
        handle.invert()
    mug = trimesh.boolean.union([body, handle], engine="manifold")
    pieces = [np.asarray(body.vertices)]
    for k in range(0, nM, 3):
        pieces.append(rings[[(k + j) % nM for j in range(4)]].reshape(-1, 3))
    return np.asarray(mug.vertices), np.asarray(mug.faces), pieces
