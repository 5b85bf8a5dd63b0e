"""The object model and the inscribed sphere, each against an independent reference
(docs/objects.md sections 1-2)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cagegrasp.cli import main
from cagegrasp.design.objects import BUNDLED, inscribed_sphere, load_object, mesh_object, parse_spec
from cagegrasp.design.objects.inscribed import chebyshev_center, face_planes, winding_number
from cagegrasp.exceptions import BadMeshError, ObjectError, UnknownKeyError

PRIMITIVE_CASES = [  # spec, the closed-form radius by hand
    ("sphere:40", 40.0),
    ("box:60,40,30", 15.0),
    ("cylinder:20,100", 20.0),
    ("cylinder:50,30", 15.0),
    ("capsule:25,80", 25.0),
    ("ellipsoid:50,40,30", 30.0),
]


@pytest.mark.parametrize("spec,r", PRIMITIVE_CASES)
def test_primitive_closed_form(spec, r):
    ins = inscribed_sphere(load_object(spec))
    assert ins.best.radius == pytest.approx(r, abs=1e-12)
    assert ins.best.bound == 0.0
    assert np.allclose(ins.best.center, 0.0)


@pytest.mark.parametrize("spec,r", PRIMITIVE_CASES)
def test_meshed_primitive_against_closed_form(spec, r):
    """The meshed primitive (convex: the Chebyshev LP) against the closed form. The mesh is
    inscribed in the primitive (its vertices lie on the surface), so its radius is at most the
    closed form, and at least the closed form less the faceting: the smallest distance from the
    primitive's centre (its centre of symmetry, so a Chebyshev centre) to a face plane."""
    obj = load_object(spec)
    mesh = obj.trimesh()
    m = mesh_object(mesh.vertices, mesh.faces, name=spec)
    ins = inscribed_sphere(m)
    assert ins.method.startswith("Chebyshev")
    n, b = face_planes(np.asarray(mesh.vertices), np.asarray(mesh.faces))
    at_centre = float(np.min(b))                  # distance from the origin to the nearest plane
    assert ins.best.radius - ins.best.bound <= r + 1e-9
    assert abs(ins.best.radius - at_centre) <= ins.best.bound + 1e-7
    assert r - at_centre < 0.01 * r               # the faceting is fine


def test_lp_against_brute_force_grid():
    """A random convex hull: the LP's radius against the maximum over a dense grid of the
    signed distance ``min_f (b_f - n_f . x)`` (exact inside a convex polytope), which is within
    ``h sqrt(3) / 2`` below the true maximum (1-Lipschitz)."""
    import trimesh
    rng = np.random.default_rng(7)
    pts = rng.normal(size=(60, 3)) * np.array([40.0, 25.0, 15.0])
    hull = trimesh.convex.convex_hull(pts)
    sph = chebyshev_center(hull.vertices, hull.faces)
    n, b = face_planes(np.asarray(hull.vertices), np.asarray(hull.faces))
    lo, hi = hull.bounds
    h = 0.8
    axes = [np.arange(lo[i], hi[i] + h, h) for i in range(3)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    best = -np.inf
    for chunk in np.array_split(g, 40):
        best = max(best, float(np.max(np.min(b[None] - chunk @ n.T, axis=1))))
    assert best <= sph.radius + sph.bound + 1e-9
    assert sph.radius - sph.bound <= best + h * math.sqrt(3) / 2
    # the centre is inside and its distance is the radius (to the LP's tolerance)
    assert float(np.min(b - n @ np.array(sph.center))) == pytest.approx(sph.radius, abs=2 * sph.bound)


def _brute_force_max(obj, inside_analytic, h=2.0, edge=1.5):
    """The largest distance to the surface over a grid of inside points: unsigned distance to a
    dense set of surface points (every surface point is within ``edge / sqrt 3`` of one), so the
    true maximum M satisfies ``best - edge/sqrt(3) <= M <= best + h sqrt(3)/2``."""
    from scipy.spatial import cKDTree
    mesh = obj.trimesh()
    samples = _surface_samples(np.asarray(mesh.vertices), np.asarray(mesh.faces), edge)
    tree = cKDTree(np.unique(np.round(samples, 9), axis=0), balanced_tree=False,
                   compact_nodes=False)                 # (duplicates slow a k-d tree down)
    lo, hi = mesh.bounds
    axes = [np.arange(lo[i], hi[i] + h, h) for i in range(3)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    g = g[inside_analytic(g)]
    d, _ = tree.query(g)
    deep = d > 5.0                                # the analytic and the mesh inside agree there
    dd, gg = d[deep], g[deep]
    return dd, gg, edge / math.sqrt(3), h * math.sqrt(3) / 2


def _surface_samples(v, f, edge):
    """Each triangle cut into n^2 similar triangles with edges at most ``edge``; their vertices.
    A point of a triangle with longest edge e is within e / sqrt(3) of one of its vertices."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    longest = np.max([np.linalg.norm(b - a, axis=1), np.linalg.norm(c - b, axis=1),
                      np.linalg.norm(a - c, axis=1)], axis=0)
    ns = np.maximum(1, np.ceil(longest / edge)).astype(int)
    out = []
    for n in np.unique(ns):
        sel = ns == n
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = i + j <= n
        u, w = i[keep] / n, j[keep] / n
        A, B, C = a[sel][:, None], b[sel][:, None], c[sel][:, None]
        out.append((A + u[None, :, None] * (B - A) + w[None, :, None] * (C - A)).reshape(-1, 3))
    return np.concatenate(out)


def _dumbbell_inside(p):
    zj = 65.0 - math.sqrt(43.0 ** 2 - 12.0 ** 2)
    balls = (np.linalg.norm(p - [0, 0, 65.0], axis=1) < 43) | (np.linalg.norm(p - [0, 0, -65.0], axis=1) < 43)
    bar = (np.hypot(p[:, 0], p[:, 1]) < 12) & (np.abs(p[:, 2]) < zj)
    return balls | bar


def _mug_inside(p):
    body = (np.hypot(p[:, 0], p[:, 1]) < 43) & (np.abs(p[:, 2]) < 40.0)
    q = p - [53.0, 0.0, 0.0]
    tube = np.hypot(np.hypot(q[:, 0], q[:, 2]) - 28.0, q[:, 1]) < 7.0
    return body | tube


@pytest.mark.parametrize("name,inside", [("dumbbell", _dumbbell_inside), ("mug", _mug_inside)])
def test_nonconvex_against_dense_grid(name, inside):
    obj = load_object(name)
    ins = inscribed_sphere(obj)
    assert ins.method.startswith("signed-distance")
    d, g, e_surf, e_grid = _brute_force_max(obj, inside)
    best = float(d.max())
    lo, hi = ins.best.radius - ins.best.bound, ins.best.radius + ins.best.bound
    assert lo <= best + e_grid                    # sound: never above the true maximum
    assert hi >= best - e_surf                    # and no better sphere was missed
    assert ins.best.bound <= 0.06
    if name == "dumbbell":                        # two maxima, one in each ball
        assert len(ins.others) >= 1
        zs = sorted([ins.best.center[2], ins.others[0].center[2]])
        assert zs[0] == pytest.approx(-65.0, abs=1.0) and zs[1] == pytest.approx(65.0, abs=1.0)
        assert ins.others[0].radius == pytest.approx(ins.best.radius, abs=0.1)
        other = g[:, 2] > 0
        assert ins.others[0].radius + ins.others[0].bound >= float(d[other].max()) - e_surf


def test_winding_number_inside_outside():
    """1 inside and 0 outside a cube, also at points whose rays would graze edges and vertices."""
    obj = mesh_object(load_object("box:2,2,2").trimesh().vertices,
                      load_object("box:2,2,2").trimesh().faces)
    pts = np.array([[0, 0, 0], [0.5, 0.5, 0.5], [0.999, 0.999, 0.999], [1.001, 0, 0],
                    [2, 2, 2], [0, 0, 1.0 - 1e-9], [-3, 0, 0]], float)
    w = winding_number(pts, obj.vertices, obj.faces)
    assert np.allclose(w, [1, 1, 1, 0, 0, 1, 0], atol=1e-9)


def test_bundled_objects_are_valid():
    for name in BUNDLED:
        obj = load_object(name)
        mesh = obj.trimesh()
        assert mesh.is_watertight and mesh.volume > 0
        if obj.pieces:                            # the convex pieces cover the mesh
            from cagegrasp.kinematics.placement import object_geometry
            geo = object_geometry(obj)
            assert len(geo.shapes) == len(obj.pieces)


def test_spec_errors():
    for bad, word in [("box:1,2", "3 number"), ("sphere:-1", "positive"), ("sphere:abc", "not a number"),
                      ("cube:3", "one of"), ("sphere:inf", "positive"), ("sphere:1e9", "1 km"),
                      ("teapot", "bundled")]:
        with pytest.raises(ObjectError, match=word):
            load_object(bad)
    assert parse_spec("box: 60, 40 ,30").params == (60.0, 40.0, 30.0)


def _write_stl(path, v, f):
    import trimesh
    trimesh.Trimesh(v, f, process=False).export(str(path))


def test_bad_meshes_exit_2(tmp_path, capsys):
    import trimesh
    box = trimesh.creation.box(extents=(10, 10, 10))
    open_box = tmp_path / "open.stl"
    _write_stl(open_box, box.vertices, box.faces[:-2])        # one square side removed: its 4 edges are open
    flat = tmp_path / "flat.stl"
    v = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0]], float)     # a triangle, both sides
    _write_stl(flat, v, np.array([[0, 1, 2], [0, 2, 1]]))
    empty = tmp_path / "empty.stl"
    empty.write_bytes(b"")
    garbage = tmp_path / "garbage.obj"
    garbage.write_text("this is not a mesh\n\x00\x01")
    huge = tmp_path / "huge.stl"
    _write_stl(huge, box.vertices * 1e6, box.faces)
    cases = [(open_box, "4 open edges"), (flat, "zero volume"), (empty, "empty|unreadable|no triangles"),
             (garbage, "empty|unreadable|no triangles"), (huge, "1 km")]
    for path, msg in cases:
        with pytest.raises(BadMeshError, match=msg):
            load_object(str(path))
        assert main(["object", str(path)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err
    # metres: the same box read as 10 m is too large for nothing, 0.01 m is 10 mm
    small = tmp_path / "small.stl"
    _write_stl(small, box.vertices / 1000.0, box.faces)
    obj = load_object(str(small), units="m")
    assert obj.trimesh().extents == pytest.approx([10, 10, 10])


def test_object_file(tmp_path):
    import trimesh
    mesh_path = tmp_path / "part.obj"
    trimesh.creation.box(extents=(0.06, 0.04, 0.03)).export(str(mesh_path))
    (tmp_path / "part.toml").write_text('name = "part"\nmesh = "part.obj"\nunits = "m"\n')
    obj = load_object(str(tmp_path / "part.toml"))
    assert obj.name == "part"
    assert inscribed_sphere(obj).best.radius == pytest.approx(15.0, abs=1e-5)
    (tmp_path / "prim.toml").write_text('name = "carton"\nshape = "box:60,40,30"\n')
    assert load_object(str(tmp_path / "prim.toml")).params == (60.0, 40.0, 30.0)
    (tmp_path / "bad.toml").write_text('name = "x"\nshap = "box:1,1,1"\n')
    with pytest.raises(UnknownKeyError, match="did you mean 'shape'"):
        load_object(str(tmp_path / "bad.toml"))
    (tmp_path / "both.toml").write_text('shape = "box:1,1,1"\nmesh = "part.obj"\n')
    with pytest.raises(ObjectError, match="exactly one"):
        load_object(str(tmp_path / "both.toml"))


def test_object_cli_json(capsys):
    assert main(["object", "dumbbell", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["object"]) == {"name", "shape", "inscribed"}
    assert set(out["object"]["inscribed"]) == {"center", "radius", "bound"}
    assert len(out["other_spheres"]) >= 1
    assert out["watertight"] is True and out["convex"] is False
    assert main(["object", "box:60,40,30", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["volume"] == pytest.approx(72000.0)
    assert out["bounding_box"] == [[-30, -20, -15], [30, 20, 15]]
