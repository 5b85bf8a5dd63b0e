"""A mesh as an object: validation (watertight, volume, bounds) and the object from arrays (mm).

:func:`check_mesh` raises :class:`~cagegrasp.exceptions.BadMeshError` for a mesh that
is empty, not made of triangles, larger than :data:`MAX_FACES` faces or
:data:`~cagegrasp.design.scalars.MAX_LENGTH_MM`, not watertight (the count of open
edges, and of edges shared by more than two faces, is reported), inconsistently
oriented, or of zero volume; an inward-facing mesh is turned outward.
"""

from __future__ import annotations

import numpy as np

from cagegrasp.design.objects.model import ObjectModel
from cagegrasp.design.scalars import MAX_LENGTH_MM
from cagegrasp.exceptions import BadMeshError
from cagegrasp.tolerances import MIN_VOLUME_MM3

#: The largest mesh accepted (faces): bounds the memory of every algorithm on it.
MAX_FACES = 500_000


def mesh_object(vertices: np.ndarray, faces: np.ndarray, name: str = "mesh") -> ObjectModel:
    """A mesh object from arrays (mm), validated (:func:`check_mesh`)."""
    v, f = check_mesh(np.asarray(vertices, dtype=float), np.asarray(faces, dtype=np.int64),
                      "<mesh>")
    return ObjectModel(name, "mesh", (), v, f, name)


def check_mesh(v: np.ndarray, f: np.ndarray, where: str) -> tuple[np.ndarray, np.ndarray]:
    """The validated mesh (outward faces): empty, bounds, watertightness, volume, else BadMeshError."""
    if f.ndim != 2 or f.shape[0] == 0 or v.ndim != 2 or v.shape[0] == 0:
        raise BadMeshError(where, "the mesh is empty (no faces)")
    if f.shape[1] != 3 or v.shape[1] != 3:
        raise BadMeshError(where, "the mesh must be triangles in 3-D")
    if f.shape[0] > MAX_FACES:
        raise BadMeshError(where, f"the mesh has {f.shape[0]} faces, more than {MAX_FACES} allowed")
    if not np.all(np.isfinite(v)):
        raise BadMeshError(where, "the mesh has a vertex that is not finite")
    if np.abs(v).max() > MAX_LENGTH_MM:
        raise BadMeshError(where, f"a vertex is {np.abs(v).max():.6g} mm from the origin, more "
                           f"than {MAX_LENGTH_MM:g} mm (1 km); is --object-units right?")
    if f.min() < 0 or f.max() >= v.shape[0]:
        raise BadMeshError(where, "a face refers to a vertex that does not exist")
    import trimesh
    mesh = trimesh.Trimesh(v, f, process=True)
    if len(mesh.faces) == 0:
        raise BadMeshError(where, "the mesh is empty (every face is degenerate)")
    edges = np.sort(mesh.edges, axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    open_edges = int(np.sum(counts == 1))
    nonmanifold = int(np.sum(counts > 2))
    if open_edges or nonmanifold:
        raise BadMeshError(where, f"not watertight: {open_edges} open edges and {nonmanifold} "
                           "edges shared by more than two faces", open_edges)
    if not mesh.is_winding_consistent:
        raise BadMeshError(where, "the faces' orientations are inconsistent (not an oriented surface)")
    vol = float(mesh.volume)
    if vol < 0.0:
        mesh.invert()
        vol = -vol
    if vol <= MIN_VOLUME_MM3:
        raise BadMeshError(where, f"the mesh encloses zero volume ({vol:.3g} mm^3)")
    return np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int64)


