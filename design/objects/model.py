"""The object model: a primitive or a watertight mesh, in its own frame, in mm.

An :class:`ObjectModel` is what every layer above sees of an object to grasp
(docs/objects.md section 1):

* **primitives**, all lengths in mm, each centred at the origin of its frame:
  ``sphere:R``; ``box:X,Y,Z`` (edge lengths along x, y, z); ``cylinder:R,H``
  and ``capsule:R,H`` (axis along z; ``H`` the cylinder's height, the length of
  the capsule's straight part); ``ellipsoid:A,B,C`` (semi-axes along x, y, z);
* **meshes** (``shape = "mesh"``), kept in the frame of their file, converted to
  mm once when read (:mod:`cagegrasp.design.objects.spec`).

:meth:`ObjectModel.trimesh` gives the surface as a :class:`trimesh.Trimesh` in
the object frame (a primitive is meshed finely enough for drawing and for the
MuJoCo model; the exact geometry of a primitive is its parameters).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import trimesh

#: The primitives and the names of their parameters (mm), in the order of the spec.
PRIMITIVES = {
    "sphere": ("R",),
    "box": ("X", "Y", "Z"),
    "cylinder": ("R", "H"),
    "capsule": ("R", "H"),
    "ellipsoid": ("A", "B", "C"),
}


@dataclass(frozen=True)
class PrimitivePiece:
    """A convex piece given as a primitive (axes along the object frame's), centred at ``center``."""

    shape: str
    params: tuple[float, ...]
    center: tuple[float, float, float]

    def scaled(self, factor: float) -> "PrimitivePiece":
        return PrimitivePiece(self.shape, tuple(p * factor for p in self.params),
                              tuple(c * factor for c in self.center))


@dataclass(frozen=True)
class ObjectModel:
    """An object to grasp, in its own frame (mm).

    Attributes:
        name: a label for output (the spec, the file's stem or the TOML ``name``).
        shape: a key of :data:`PRIMITIVES` or ``"mesh"``.
        params: the primitive's parameters (mm), in the order of :data:`PRIMITIVES`;
            ``()`` for a mesh.
        vertices, faces: the mesh (mm, int); ``None`` for a primitive.
        source: where it came from (the spec string or the file path), for output.
        pieces: for a non-convex mesh, vertex sets (mm) whose convex hulls together cover the
            object (each the vertices of a part of the mesh: a polyhedron lies in the hull of
            its vertices); ``()`` if none is known. Collision checks on the hulls are
            conservative: they can only report more contact than the mesh has.
    """

    name: str
    shape: str
    params: tuple[float, ...] = ()
    vertices: np.ndarray | None = field(default=None, repr=False, compare=False)
    faces: np.ndarray | None = field(default=None, repr=False, compare=False)
    source: str = ""
    pieces: tuple = field(default=(), repr=False, compare=False)

    @property
    def is_primitive(self) -> bool:
        return self.shape in PRIMITIVES

    @property
    def spec(self) -> str:
        """The spec string (``box:60,40,30``) of a primitive, ``mesh`` for a mesh."""
        if not self.is_primitive:
            return "mesh"
        return f"{self.shape}:" + ",".join(f"{p:g}" for p in self.params)

    def trimesh(self) -> trimesh.Trimesh:
        """The surface as a ``trimesh.Trimesh`` in the object frame (mm); cached."""
        return _mesh_of(self)

    @property
    def is_convex(self) -> bool:
        """A primitive is convex; a mesh is convex when trimesh says so."""
        return True if self.is_primitive else bool(self.trimesh().is_convex)

    def scaled(self, factor: float) -> "ObjectModel":
        """The same object scaled by ``factor`` about its frame's origin."""
        if self.is_primitive:
            return ObjectModel(f"{self.name} x{factor:g}", self.shape,
                               tuple(p * factor for p in self.params), source=self.source)
        return ObjectModel(f"{self.name} x{factor:g}", "mesh", (),
                           np.asarray(self.vertices) * factor, self.faces, self.source,
                           tuple(pc.scaled(factor) if isinstance(pc, PrimitivePiece)
                                 else np.asarray(pc) * factor for pc in self.pieces))

    def support_radius(self) -> float:
        """The largest distance (mm) from the frame's origin to a point of the object."""
        p = self.params
        if self.shape == "sphere":
            return p[0]
        if self.shape == "box":
            return 0.5 * float(np.linalg.norm(p))
        if self.shape == "cylinder":
            return float(np.hypot(p[0], p[1] / 2))
        if self.shape == "capsule":
            return p[0] + p[1] / 2
        if self.shape == "ellipsoid":
            return max(p)
        return float(np.linalg.norm(self.vertices, axis=1).max())


@functools.lru_cache(maxsize=64)
def _mesh_cached(shape: str, params: tuple) -> "object":
    import trimesh
    p = params
    if shape == "sphere":
        return trimesh.creation.icosphere(subdivisions=4, radius=p[0])
    if shape == "box":
        return trimesh.creation.box(extents=p)
    if shape == "cylinder":
        return trimesh.creation.cylinder(radius=p[0], height=p[1], sections=96)
    if shape == "capsule":
        return trimesh.creation.capsule(height=p[1], radius=p[0], count=[48, 48])
    if shape == "ellipsoid":
        m = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
        m.apply_scale(p)
        return m
    raise ValueError(shape)


def _mesh_of(obj: ObjectModel):
    import trimesh
    if obj.is_primitive:
        return _mesh_cached(obj.shape, tuple(obj.params)).copy()
    return trimesh.Trimesh(np.asarray(obj.vertices, dtype=float), np.asarray(obj.faces),
                           process=False)
