"""Objects of any shape: primitives, meshes, object files, bundled objects, inscribed spheres.

The object model of docs/objects.md: :class:`ObjectModel` (in its own frame, mm),
:func:`load_object` (a spec, a bundled name, a mesh or an object file, validated),
:func:`inscribed_sphere` (the largest inscribed sphere with its bound, and the other
local maxima).
"""

from cagegrasp.design.objects.bundled import BUNDLED, bundled
from cagegrasp.design.objects.inscribed import Inscribed, Sphere, inscribed_sphere
from cagegrasp.design.objects.mesh import mesh_object
from cagegrasp.design.objects.model import PRIMITIVES, ObjectModel
from cagegrasp.design.objects.spec import load_mesh, load_object, parse_spec

__all__ = ["BUNDLED", "bundled", "Inscribed", "Sphere", "inscribed_sphere", "PRIMITIVES",
           "ObjectModel", "load_mesh", "load_object", "mesh_object", "parse_spec"]
