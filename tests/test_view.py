"""The 3-D view: an offline page, a .glb at true size, the pocket against the exact check.

The pocket is checked against quantities computed without its grid: the exact
distance to the rigid bodies at each point (analytic) and the exact check's
escape threshold ``E`` (its own refined grids and bounds). A ball centred at
``p`` with ``f(p) < R`` overlaps a rigid part (outside the pocket); one at a
distant point (beyond the bodies' reach, above their top) with ``f(p) >= R`` is
outside it; one joined to the anchor by a straight segment along which
``f > R`` lies in the anchor's component of ``{f > R}``, whose escape value is
``E < R``: inside. Points within the pocket's bound of the level ``f = R`` are
not judged. Inside/outside of the written mesh is its winding number
(the sum of its triangles' solid angles, van Oosterom and Strackee's formula).
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from cagegrasp.cli import main
from cagegrasp.design.hand import load_design
from cagegrasp.kinematics.exact import exact_grasp_range, hand_bodies, hand_problem
from cagegrasp.studies.view import cage_pocket, hand_view

R_BALL = 42.5


def urls(text: str) -> list[str]:
    """``http(s)://`` outside JavaScript/CSS block comments, HTML comments and line comments."""
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    text = re.sub(r"<!--.*?-->", "", text, flags=re.S)
    text = re.sub(r"(?m)(^|\s)//.*$", "", text)
    return re.findall(r"https?://\S{0,40}", text)


def winding(mesh, points: np.ndarray) -> np.ndarray:
    """The winding number of a closed triangle mesh about each point (1 inside, 0 outside)."""
    tri = np.asarray(mesh.triangles)  # (m, 3, 3)
    out = []
    for p in points:
        a, b, c = (tri[:, k, :] - p for k in range(3))
        la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
        num = np.einsum("ij,ij->i", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la
               + np.einsum("ij,ij->i", c, a) * lb)
        out.append(np.sum(2.0 * np.arctan2(num, den)) / (4.0 * math.pi))
    return np.array(out)


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    path = tmp_path_factory.mktemp("view") / "maeda.html"
    res = hand_view(load_design("maeda2012"), 0.0, 30.0, path, radius=R_BALL, pocket=True)
    return path, res


def test_page_is_offline_and_small(page):
    path, res = page
    text = path.read_text(encoding="utf-8")
    assert urls(text) == []
    assert "<script src" not in text and "<link" not in text and "@import" not in text
    assert res.bytes == path.stat().st_size <= 2_000_000
    assert "three.js" in text.lower() or "THREE" in text  # the library is inlined
    for entry in ("links (cuboids)", "knuckles", "foam (27 mm", "ball R = 42.5 mm",
                  "cage pocket", "units: mm", "h_star", "h_open"):
        assert entry in text, entry


def test_compact_gripper_with_pocket_is_small(tmp_path):
    res = hand_view(load_design("compact_gripper"), 0.0, 30.0, tmp_path / "c.html", radius=21.0,
                    pocket=True)
    assert res.pocket.mesh is not None  # E = 19.1 < 21 < F = 23.7 mm at this pose
    assert res.bytes <= 2_000_000


def test_glb_is_the_hand_at_true_size_upright(tmp_path):
    """Metres, y up: the ball's centre at y = z_fit, the links' boxes of the design's sizes."""
    import trimesh

    from cagegrasp.kinematics.quantities import pose_quantities

    design = load_design("maeda2012")
    out = tmp_path / "hand.glb"
    hand_view(design, 0.0, 30.0, out, radius=R_BALL)
    scene = trimesh.load(out, file_type="glb")
    q = pose_quantities(design, 0.0, 30.0)
    world = {}  # node name -> its mesh in the file's world frame (metres, y up)
    for node in scene.graph.nodes_geometry:
        transform, geom = scene.graph[node]
        world[node] = scene.geometry[geom].copy().apply_transform(transform)
    names = list(world)
    assert sum("links" in n for n in names) == 9
    assert sum("knuckles" in n for n in names) == 6
    assert sum("foam" in n for n in names) == 9
    ball = next(world[n] for n in names if "ball" in n)
    assert ball.bounding_box.centroid == pytest.approx([0.0, q.z_fit * 1e-3, 0.0], abs=1e-6)
    assert ball.extents == pytest.approx([2 * R_BALL * 1e-3] * 3, rel=2e-3)
    lengths = []
    for link in (world[n] for n in names if "links" in n):
        # a cuboid of the design's thickness and width and one link's length (metres)
        ext = sorted(link.bounding_box_oriented.primitive.extents)
        match = [L for L in design.link_lengths if sorted(
            [design.link_thickness * 1e-3, design.link_width * 1e-3, L * 1e-3]) == pytest.approx(ext, rel=1e-6)]
        assert match, ext
        lengths.append(match[0])
    assert sorted(lengths) == sorted(3 * list(design.link_lengths))
    lo = np.min([m.bounds[0] for m in world.values()], axis=0)
    assert lo[1] == pytest.approx(-design.palm_thickness * 1e-3, abs=1e-9)  # the palm's bottom


def test_pocket_agrees_with_the_exact_check():
    design = load_design("maeda2012")
    ex = exact_grasp_range(design, 0.0, 30.0, tolerance=0.5)
    assert ex.escape + ex.escape_bound < R_BALL < ex.fit - ex.fit_bound  # a caged ball
    pocket = cage_pocket(design, 0.0, 30.0, R_BALL)
    bodies = hand_bodies(design, 0.0, 30.0)
    r_ext, _, z_top = bodies.rigid.extent()
    anchor = hand_problem(design, 0.0, 30.0).anchor
    b = pocket.bound
    rng = np.random.default_rng(7)
    judged, inside_ref = [], []
    lo, hi = pocket.mesh.bounds[0] - 2 * b, pocket.mesh.bounds[1] + 2 * b
    while len(judged) < 20:  # ten of each side, drawn about the pocket and anywhere
        if rng.random() < 0.7:
            p = rng.uniform(lo, hi)
        else:
            p = rng.uniform([-1.3 * r_ext, -1.3 * r_ext, -5.0], [1.3 * r_ext, 1.3 * r_ext, z_top + 30])
        f = float(bodies.rigid.at_points(p[None])[0])
        if f < R_BALL - b:
            ref = False
        elif f > R_BALL + b and (math.hypot(p[0], p[1]) >= r_ext or p[2] >= z_top):
            ref = False
        else:
            seg = anchor + np.linspace(0, 1, 400)[:, None] * (p - anchor)
            if float(bodies.rigid.at_points(seg).min()) > R_BALL + b:
                ref = True
            else:
                continue  # not decided without a grid: not judged
        if sum(r == ref for r in inside_ref) >= 10:
            continue
        judged.append(p)
        inside_ref.append(ref)
    w = winding(pocket.mesh, np.array(judged))
    assert np.all((np.abs(w) < 1e-6) | (np.abs(w - 1) < 1e-6)), "the mesh is closed"
    assert list(w > 0.5) == inside_ref
    assert sum(inside_ref) == 10


def test_pocket_is_the_escape_field_below_the_radius():
    """The components without a distant node (the pocket's rule) equal ``{f >= R, esc < R}``."""
    from cagegrasp.kinematics.exact.escape import escape_field, seeded
    from cagegrasp.kinematics.quantities import pose_quantities
    from cagegrasp.studies.view import pocket_grid

    design = load_design("maeda2012")
    q = pose_quantities(design, 0.0, 30.0)
    bodies = hand_bodies(design, 0.0, 30.0)
    _, _, _, axes, seeds = pocket_grid(design, q, bodies, nodes=60_000)
    f = bodies.rigid.evaluate(axes)
    seeds = seeds & (f > 0)
    esc = escape_field(f, seeds)
    for r in (30.0, 40.0, R_BALL, 48.0):
        free = f >= r
        assert np.array_equal(free & ~seeded(free, seeds), free & (esc < r)), r


def test_cli_view_json_and_glb(tmp_path, capsys):
    out = tmp_path / "v.glb"
    code = main(["view", "maeda2012", "--q1", "0", "--q2", "30", "--radius", "42.5", "--pocket",
                 "--out", str(out), "--json"])
    assert code == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["path"] == str(out) and payload["bytes"] == out.stat().st_size
    assert out.read_bytes()[:4] == b"glTF"
    assert payload["pocket"]["empty"] is False and payload["pocket"]["presses_foam"] == 1.0


@pytest.mark.parametrize("args, field", [
    (["--pocket"], "--pocket"),
    (["--soft-room"], "--soft-room"),
    (["--radius", "-3"], "radius"),
    (["--radius", "nan"], "radius"),
    (["--q2", "300"], "q2"),
])
def test_cli_view_bad_input(tmp_path, capsys, args, field):
    argv = ["view", "maeda2012", "--q1", "0", "--q2", "30", "--out", str(tmp_path / "v.html")]
    if "--q2" in args:
        argv[argv.index("--q2") + 1] = args[1]
        args = []
    code = main(argv + args)
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and field in err, err
    assert not (tmp_path / "v.html").exists()


@pytest.mark.parametrize("name, why", [("v.png", "must end in .html or .glb"),
                                       ("missing/v.html", "does not exist")])
def test_cli_view_bad_out(tmp_path, capsys, name, why):
    code = main(["view", "maeda2012", "--q1", "0", "--q2", "30", "--out", str(tmp_path / name)])
    err = capsys.readouterr().err
    assert code == 2 and "--out" in err and why in err


def test_soft_room_against_the_exact_soft_end():
    """The soft room (pocket centres clear of the foam) exists where R < S and not where R > S.

    The counterexample of notebook 04 (a pocket (24) misses): E = 22.27, S = 24.10 mm
    (the exact check, tolerance 0.25); a 22.8 mm ball there sits free on the axis. At
    maeda2012 (0, 30), S = 27.9 mm, far below 42.5: the ball presses the foam everywhere.
    """
    bad = load_design("compact_gripper").replace(
        name="counterexample", finger_base_radius=35.18788788895648,
        link_thickness=13.01691040330564,
        link_lengths=(18.508065105257987, 22.448972353461812, 28.339480979771373),
        link_width=12.246044604381328, foam=4.987863248303388, max_strain=0.7551516248693426)
    q1, q2 = -2.7597556233630964, 50.97659671902995
    ex = exact_grasp_range(bad, q1, q2, tolerance=0.25)
    R = 22.8
    pocket = cage_pocket(bad, q1, q2, R, soft_room=True)
    assert ex.escape + ex.escape_bound + pocket.bound < ex.soft_sup - ex.soft_bound  # room to see
    assert pocket.soft_room is not None and pocket.soft_room.is_watertight
    soft = hand_bodies(bad, q1, q2).soft.at_points(pocket.soft_room.vertices)
    assert np.all(np.abs(soft - R) <= pocket.bound)  # its surface is the foam's level R
    assert not pocket.presses_foam.all()  # and the pocket shows where the ball sits free

    maeda = cage_pocket(load_design("maeda2012"), 0.0, 30.0, R_BALL, soft_room=True)
    ex2 = exact_grasp_range("maeda2012", 0.0, 30.0, tolerance=0.5)
    assert ex2.soft_sup + ex2.soft_bound + maeda.bound < R_BALL
    assert maeda.soft_room is None and maeda.presses_foam.all()


def test_an_extra_mesh_is_placed_in_the_hand_frame(tmp_path):
    """The hook for objects of any shape: a mesh and its 4x4 placement in the hand frame (mm)."""
    import trimesh

    from cagegrasp.studies.view_scene import placed

    pose = np.eye(4)
    pose[:3, 3] = [5.0, -7.0, 60.0]
    cube = placed(trimesh.creation.box(extents=(10.0, 20.0, 30.0)), pose, (0.2, 0.2, 0.9, 1.0),
                  "object: a 10 x 20 x 30 mm box")
    out = tmp_path / "object.glb"
    hand_view(load_design("maeda2012"), 0.0, 30.0, out, extra=[cube])
    scene = trimesh.load(out, file_type="glb")
    node = next(n for n in scene.graph.nodes_geometry if "object" in n)
    transform, geom = scene.graph[node]
    m = scene.geometry[geom].copy().apply_transform(transform)
    # metres, y up: (x, y, z) -> (x, z, -y)
    assert m.bounds[0] == pytest.approx([0.0, 0.045, -0.003], abs=1e-9)
    assert m.bounds[1] == pytest.approx([0.010, 0.075, 0.017], abs=1e-9)


def test_cli_view_object_at_its_placement(tmp_path, capsys):
    """``view --object``: the object's mesh lands at ``T_hand_object`` (its volume is the closed
    form's, its centroid the placement's translation, glTF metres with y up), the two poses are
    inverses; an object without a placement is exit 1 with the blocking part named."""
    import trimesh

    out = tmp_path / "can.glb"
    assert main(["view", "maeda2012", "--q1", "0", "--q2", "35", "--object", "cylinder:42,80",
                 "--out", str(out), "--json"]) == 0
    js = json.loads(capsys.readouterr().out)
    T = np.array(js["placement"]["T_hand_object"])
    assert np.array(js["placement"]["T_object_palm"]) @ T == pytest.approx(np.eye(4), abs=1e-9)
    scene = trimesh.load(out, file_type="glb")
    node = next(n for n in scene.graph.nodes_geometry if "object" in n)
    transform, geom = scene.graph[node]
    m = scene.geometry[geom].copy().apply_transform(transform)
    assert m.volume == pytest.approx(math.pi * 42.0 ** 2 * 80.0 * 1e-9, rel=0.01)   # m^3, meshed
    x, y, z = T[:3, 3] * 1e-3
    assert m.center_mass == pytest.approx([x, z, -y], abs=1e-6)
    assert main(["view", "maeda2012", "--q1", "0", "--q2", "30", "--object", "box:100,90,88",
                 "--out", str(tmp_path / "box.html"), "--json"]) == 1
    js = json.loads(capsys.readouterr().out)
    assert js["placement"] is None and "finger" in js["limiting"]
