"""Reading an object: a primitive spec, a bundled name, a mesh file or a TOML object file.

:func:`load_object` accepts (docs/objects.md section 1):

* a primitive spec ``shape:p1,p2,...`` in mm (:data:`~cagegrasp.design.objects.model.PRIMITIVES`);
* a bundled object's name (:data:`~cagegrasp.design.objects.bundled.BUNDLED`);
* a mesh file read by trimesh (``.stl``, ``.obj``, ``.ply``, ``.glb``, ``.gltf``), in
  ``units`` (``"mm"`` or ``"m"``, converted to mm here, :mod:`cagegrasp.units`);
* an object file (``.toml``) with the keys ``name`` (optional), ``shape`` (a spec or a
  bundled name) or ``mesh`` (a path, relative to the file), and ``units`` (optional).

Every mesh is validated (:func:`check_mesh`): readable, not empty, watertight (the
count of open edges is reported), of positive volume, within the physical bounds
(every coordinate within :data:`~cagegrasp.design.scalars.MAX_LENGTH_MM`, at most
:data:`MAX_FACES` faces, a file of at most :data:`MAX_FILE_BYTES`). Bad input
raises :class:`~cagegrasp.exceptions.ObjectError` or
:class:`~cagegrasp.exceptions.BadMeshError` (exit 2).
"""

from __future__ import annotations

import difflib
import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from cagegrasp.design.objects.mesh import MAX_FACES, check_mesh, mesh_object  # noqa: F401
from cagegrasp.design.objects.model import PRIMITIVES, ObjectModel
from cagegrasp.design.scalars import MAX_LENGTH_MM
from cagegrasp.exceptions import BadMeshError, ObjectError, UnknownKeyError
from cagegrasp.units import m_to_mm

#: Mesh file suffixes read by trimesh.
MESH_SUFFIXES = (".stl", ".obj", ".ply", ".glb", ".gltf", ".off")
#: The largest mesh file accepted (bytes).
MAX_FILE_BYTES = 200 * 2 ** 20
#: Units of a mesh file and their factor to mm.
UNITS = {"mm": 1.0, "m": m_to_mm(1.0)}
#: The keys of an object file.
OBJECT_KEYS = ("name", "shape", "mesh", "units")

_SPEC = re.compile(r"^\s*([A-Za-z]+)\s*:\s*(.*)$")


def load_object(value: Any, units: str = "mm", field: str = "object") -> ObjectModel:
    """An :class:`ObjectModel` from a spec, a bundled name, a mesh file, an object file or itself."""
    if isinstance(value, ObjectModel):
        return value
    if not isinstance(value, (str, os.PathLike)):
        raise ObjectError(field, value, "must be a primitive spec (e.g. box:60,40,30), a bundled "
                          "object's name, a mesh file or an object file, not "
                          f"{type(value).__name__}")
    if units not in UNITS:
        raise ObjectError("object_units", units, "must be mm or m")
    text = os.fspath(value)
    m = _SPEC.match(text)
    if m and not Path(text).exists():
        return parse_spec(text, field)
    from cagegrasp.design.objects.bundled import BUNDLED, bundled
    if text in BUNDLED:
        return bundled(text)
    path = Path(text)
    if path.suffix.lower() == ".toml":
        return _load_toml(path, field)
    if path.suffix.lower() in MESH_SUFFIXES:
        return load_mesh(path, units)
    close = difflib.get_close_matches(text, list(BUNDLED) + list(PRIMITIVES), n=1, cutoff=0.6)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    raise ObjectError(field, text, "must be a primitive spec (" + ", ".join(
        f"{k}:{','.join(v)}" for k, v in PRIMITIVES.items()) + " in mm), a bundled object ("
        + ", ".join(BUNDLED) + "), a mesh file (" + ", ".join(MESH_SUFFIXES)
        + ") or an object file (.toml)" + hint)


def parse_spec(text: str, field: str = "object") -> ObjectModel:
    """A primitive from ``shape:p1,p2,...`` (mm)."""
    m = _SPEC.match(text)
    if not m:
        raise ObjectError(field, text, "a primitive spec is shape:numbers, e.g. box:60,40,30")
    shape = m.group(1).lower()
    if shape not in PRIMITIVES:
        close = difflib.get_close_matches(shape, list(PRIMITIVES), n=1, cutoff=0.5)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise ObjectError(field, text, "the shape must be one of " + ", ".join(PRIMITIVES) + hint)
    names = PRIMITIVES[shape]
    parts = [p.strip() for p in m.group(2).split(",")] if m.group(2).strip() else []
    usage = f"{shape}:{','.join(names)} (mm)"
    if len(parts) != len(names):
        raise ObjectError(field, text, f"{shape} takes {len(names)} number(s): {usage}")
    vals = []
    for name, p in zip(names, parts):
        try:
            x = float(p)
        except ValueError:
            raise ObjectError(field, text, f"{name} = {p!r} is not a number: {usage}") from None
        if not math.isfinite(x) or x <= 0.0:
            raise ObjectError(field, text, f"{name} = {p} must be a positive length: {usage}")
        if x > MAX_LENGTH_MM:
            raise ObjectError(field, text, f"{name} = {p} must be at most {MAX_LENGTH_MM:g} mm (1 km)")
        vals.append(x)
    return ObjectModel(text.strip(), shape, tuple(vals), source=text.strip())


def load_mesh(path: str | os.PathLike, units: str = "mm", name: str | None = None) -> ObjectModel:
    """A mesh object from a file (trimesh), converted to mm and validated (:func:`check_mesh`)."""
    path = Path(path)
    if units not in UNITS:
        raise ObjectError("object_units", units, "must be mm or m")
    try:
        size = path.stat().st_size
    except OSError as e:
        raise BadMeshError(path, f"unreadable: {e.strerror or e}") from None
    if size > MAX_FILE_BYTES:
        raise BadMeshError(path, f"the file has {size} bytes, more than {MAX_FILE_BYTES} allowed")
    import trimesh
    try:
        mesh = trimesh.load(str(path), force="mesh", process=True)
    except Exception as e:  # trimesh raises many types for a bad file
        raise BadMeshError(path, f"unreadable as a mesh: {type(e).__name__}: {e}"[:300]) from None
    if not isinstance(mesh, trimesh.Trimesh):
        raise BadMeshError(path, "unreadable as a mesh: no triangles in the file")
    v = np.asarray(mesh.vertices, dtype=float) * UNITS[units]
    f = np.asarray(mesh.faces, dtype=np.int64)
    v, f = check_mesh(v, f, str(path))
    return ObjectModel(name or path.stem, "mesh", (), v, f, str(path))


def _load_toml(path: Path, field: str) -> ObjectModel:
    try:
        import tomllib
    except ModuleNotFoundError:  # Python < 3.11
        import tomli as tomllib
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except OSError as e:
        raise ObjectError(field, str(path), f"unreadable object file: {e.strerror or e}") from None
    except tomllib.TOMLDecodeError as e:
        raise ObjectError(field, str(path), f"not valid TOML: {e}") from None
    for key in data:
        if key not in OBJECT_KEYS:
            raise UnknownKeyError(key, OBJECT_KEYS, source=f"object file {path}")
    for key in ("name", "shape", "mesh", "units"):
        if key in data and not isinstance(data[key], str):
            raise ObjectError(key, data[key], f"must be a string (object file {path})")
    if ("shape" in data) == ("mesh" in data):
        raise ObjectError("shape", str(path), "an object file has exactly one of the keys "
                          "'shape' (a primitive spec or a bundled name) and 'mesh' (a path)")
    units = data.get("units", "mm")
    if units not in UNITS:
        raise ObjectError("units", units, f"must be mm or m (object file {path})")
    if "shape" in data:
        obj = load_object(data["shape"], units, field="shape")
        if obj.source.endswith(".toml"):
            raise ObjectError("shape", data["shape"], "must be a spec or a bundled name")
    else:
        mesh_path = Path(data["mesh"])
        if not mesh_path.is_absolute():
            mesh_path = path.parent / mesh_path
        obj = load_mesh(mesh_path, units)
    name = data.get("name", path.stem)
    return ObjectModel(name, obj.shape, obj.params, obj.vertices, obj.faces, str(path))
