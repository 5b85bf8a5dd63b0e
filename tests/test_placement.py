"""Placement of the real shape against the rigid parts (docs/objects.md section 3), against
brute-force point sampling of the volumes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cagegrasp.cli import main
from cagegrasp.design.hand import load_design
from cagegrasp.design.objects import inscribed_sphere, load_object, mesh_object
from cagegrasp.kinematics.placement import (
    NoPlacement,
    Placement,
    closing_clearance,
    euler_zyz,
    fit,
    open_pose,
    rigid_parts,
    search_placement,
    sphere_heights,
    transform,
)
from cagegrasp.kinematics.quantities import check_pose

DESIGN = load_design("maeda2012")
POSE = (0.0, 30.0)


def _grid_in_box(half, step):
    axes = [np.arange(-h, h + 1e-9, step) if h > step else np.array([0.0]) for h in half]
    axes = [np.unique(np.concatenate([a, [-h, h]])) for a, h in zip(axes, half)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def _inside_part(part, pts_h):
    """Points (hand frame) inside a rigid part, from the part's dimensions (not coal)."""
    loc = (pts_h - part.p) @ part.R                  # part frame
    name = type(part.shape).__name__
    if name == "Box":
        half = np.asarray(part.shape.halfSide)
        return np.all(np.abs(loc) <= half + 1e-9, axis=1)
    r, hl = part.shape.radius, part.shape.halfLength
    return (np.hypot(loc[:, 0], loc[:, 1]) <= r + 1e-9) & (np.abs(loc[:, 2]) <= hl + 1e-9)


def _distance_to_part(part, pts_h):
    loc = (pts_h - part.p) @ part.R
    if type(part.shape).__name__ == "Box":
        half = np.asarray(part.shape.halfSide)
        q = np.abs(loc) - half
        return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)
    r, hl = part.shape.radius, part.shape.halfLength
    q = np.stack([np.hypot(loc[:, 0], loc[:, 1]) - r, np.abs(loc[:, 2]) - hl], 1)
    return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)


def _box_samples(dims, step):
    """Points of a box's volume and a denser set on its surface (object frame)."""
    half = np.asarray(dims) / 2.0
    vol = _grid_in_box(half, step)
    surf = _grid_in_box(half, step / 2)
    surf = surf[np.any(np.isclose(np.abs(surf), half), axis=1)]
    return vol, surf


def test_fit_against_point_sampling():
    """Random placements of a box near the cage: coal's signed distance against the analytic
    distance of dense surface samples (positive clearance) and against volume samples found
    inside a part (penetration)."""
    dims = (70.0, 50.0, 40.0)
    obj = load_object("box:70,50,40")
    vol, surf = _box_samples(dims, 2.0)
    parts = rigid_parts(DESIGN, *POSE)
    rng = np.random.default_rng(3)
    seen = {"clear": 0, "hit": 0}
    for _ in range(40):
        R = euler_zyz(*rng.uniform([0, 0, 0], [360, 180, 360]))
        t = rng.uniform([-15, -15, 35], [15, 15, 70])
        T = transform(R, t)
        c = fit(DESIGN, obj, T, *POSE)
        pts_s = surf @ R.T + t
        pts_v = vol @ R.T + t
        if c.clearance > 0:
            d_bf = min(float(_distance_to_part(p, pts_s).min()) for p in parts)
            assert d_bf >= c.clearance - 1e-6           # samples are object points
            assert d_bf <= c.clearance + 1.0            # surface spacing 1 mm: within 1 mm
            assert not any(_inside_part(p, pts_v).any() for p in parts)
            seen["clear"] += 1
        elif c.clearance < -2.0:
            assert any(_inside_part(p, pts_v).any() or _inside_part(p, pts_s).any() for p in parts)
            seen["hit"] += 1
    assert seen["clear"] >= 3 and seen["hit"] >= 3


def _notched_block():
    import trimesh
    big = trimesh.creation.box(extents=(400, 400, 400))
    notch = trimesh.creation.box(extents=(100, 100, 100))
    notch.apply_translation((180, 180, 180))
    m = trimesh.boolean.difference([big, notch], engine="manifold")
    return mesh_object(m.vertices, m.faces, name="notched block")


def test_link_wholly_inside_a_nonconvex_object():
    """A non-convex mesh (no convex pieces: the BVH surface path) that holds a link entirely: the
    surfaces do not touch, the containment test reports the penetration; point sampling of the
    link's volume confirms every point is inside the object."""
    obj = _notched_block()
    assert not obj.is_convex and not obj.pieces
    parts = rigid_parts(DESIGN, *POSE)
    link = next(p for p in parts if p.name == "finger 0's proximal link")
    T = transform(np.eye(3), link.p)                  # the block centred on the link
    c = fit(DESIGN, obj, T, *POSE)
    assert c.clearance < 0 and "wholly inside" in c.part
    half = np.asarray(link.shape.halfSide)
    pts = _grid_in_box(half, 3.0) @ link.R.T + link.p - T[:3, 3]
    inside = np.all(np.abs(pts) <= 200, axis=1) & ~np.all(pts >= 130, axis=1)
    assert inside.all()
    # far away from every part it is clear, with the surface distance
    T2 = transform(np.eye(3), (0.0, 0.0, 2000.0))
    assert fit(DESIGN, obj, T2, *POSE).clearance > 1000


def test_box_caged_sphere_but_corners_hit_everywhere():
    """The bundled box's sphere (44 mm) is caged and grasped at (0, 30) by the conditions, but its
    edges hit a link at every orientation: no placement, and the blocking part is named. Point
    sampling confirms a penetration for random orientations and heights of the fit stretch."""
    obj = load_object("box")
    ins = inscribed_sphere(obj)
    r = ins.best.certain
    assert check_pose(DESIGN, *POSE, radius=r).holds
    res = search_placement(DESIGN, obj, ins, *POSE)
    assert isinstance(res, NoPlacement)
    assert res.best_clearance < 0
    assert "the box's" in res.limiting and ("finger" in res.limiting or "palm" in res.limiting)
    z0, zlo, zhi = sphere_heights(DESIGN, r, *POSE)
    parts = rigid_parts(DESIGN, *POSE)
    vol, surf = _box_samples(obj.params, 4.0)
    pts_obj = np.vstack([vol, surf])
    rng = np.random.default_rng(5)
    for _ in range(60):
        R = euler_zyz(*rng.uniform([0, 0, 0], [360, 180, 360]))
        t = np.array([0.0, 0.0, rng.uniform(zlo, zhi)])
        pts = pts_obj @ R.T + t
        assert any(_inside_part(p, pts).any() for p in parts)


def test_box_infeasible_cli(capsys):
    assert main(["check", "maeda2012", "--q1", "0", "--q2", "30", "--object", "box", "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["placement"] is None and out["sphere_holds"] is True and out["holds"] is False
    assert "hits" in out["limiting"] and "finger" in out["limiting"] or "palm" in out["limiting"]
    assert out["object"]["inscribed"]["radius"] == 44.0


def _quat_to_matrix(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@pytest.mark.parametrize("spec,pose", [("ellipsoid:60,45,44", (0.0, 30.0)), ("can", (0.0, 35.0)),
                                       ("dumbbell", (0.0, 30.0))])
def test_placement_poses_and_clearance(spec, pose):
    """T_object_palm is T_hand_object's inverse; the quaternion is its rotation (Hamilton, w >= 0);
    the sphere centre is on the hand axis; the clearance at the grasp pose agrees with a fresh fit;
    the closing bound is below the clearance sampled along the path."""
    obj = load_object(spec)
    ins = inscribed_sphere(obj)
    pl = search_placement(DESIGN, obj, ins, *pose)
    assert isinstance(pl, Placement) and pl.clearance > 0
    T, Ti = pl.T_hand_object, pl.T_object_palm
    assert np.allclose(T @ Ti, np.eye(4), atol=1e-12) and np.allclose(Ti @ T, np.eye(4), atol=1e-12)
    q = pl.quaternion_wxyz
    assert q[0] >= 0 and abs(np.linalg.norm(q) - 1) < 1e-12
    assert np.allclose(_quat_to_matrix(q), T[:3, :3], atol=1e-9)
    assert np.allclose(pl.position, T[:3, 3])
    j = pl.to_json()
    assert set(j) >= {"T_hand_object", "T_object_palm", "quaternion_wxyz", "position", "clearance"}
    assert fit(DESIGN, obj, T, *pose).clearance == pytest.approx(pl.fit_clearance, abs=1e-9)
    qo = open_pose(DESIGN)
    sampled = min(fit(DESIGN, obj, T, qo[0] + s * (pose[0] - qo[0]), qo[1] + s * (pose[1] - qo[1])
                      ).clearance for s in np.linspace(0, 1, 41))
    assert 0 < pl.closing_clearance <= sampled + 1e-9


def test_closing_detects_a_sweep():
    """A small ball clear of the rigid parts at the open pose and at the grasp pose, placed where
    finger 0's distal link passes half way: the closing check reports the contact, with the part,
    while the fit at both ends is clear."""
    obj = load_object("sphere:3")
    qo = open_pose(DESIGN)
    found = 0
    for grasp in [(30.0, 30.0), (40.0, 40.0), (20.0, 50.0), (50.0, 20.0), (10.0, 40.0)]:
        mid = (0.5 * (qo[0] + grasp[0]), 0.5 * (qo[1] + grasp[1]))
        distal = next(p for p in rigid_parts(DESIGN, *mid) if p.name == "finger 0's distal link")
        T = transform(np.eye(3), distal.p)
        assert fit(DESIGN, obj, T, *mid).clearance < 0
        if min(fit(DESIGN, obj, T, *qo).clearance, fit(DESIGN, obj, T, *grasp).clearance) <= 0.5:
            continue
        cc = closing_clearance(DESIGN, obj, T, *grasp)
        assert cc.clearance <= 0.05 and "closing path" in cc.part and "finger 0" in cc.part
        found += 1
    assert found >= 1


def test_mujoco_caging_with_the_real_shape(tmp_path):
    """MuJoCo, an independent engine: the can and the mug (its convex pieces) at their placements
    stay caged under pushes along every escape route; a ball of 20 mm (below the tip opening's
    radius, about 39.7 mm at (0, 30)) and a thin bar (30 mm across, below the side gap's half
    width) leave. The model written holds the mug's pieces."""
    pytest.importorskip("mujoco")
    from cagegrasp.sim.simulation_objects import object_caging_test, object_model_xml
    for spec, pose in (("can", (0.0, 35.0)), ("mug", (0.0, 35.0))):
        obj = load_object(spec)
        pl = search_placement(DESIGN, obj, inscribed_sphere(obj), *pose)
        assert isinstance(pl, Placement)
        assert object_caging_test(DESIGN, *pose, obj, pl.T_hand_object).caged
    for spec, z in (("sphere:20", 50.0), ("box:30,30,200", 110.0)):
        res = object_caging_test(DESIGN, *POSE, load_object(spec), transform(np.eye(3), (0, 0, z)))
        assert not res.caged
    mug = load_object("mug")
    xml = object_model_xml(DESIGN, 0.0, 35.0, mug, transform(np.eye(3), (0, 0, 45.0)))
    assert xml.count("object_piece_") >= len(mug.pieces)
    with pytest.raises(Exception, match="convex pieces"):
        object_caging_test(DESIGN, *POSE, _notched_block(), transform(np.eye(3), (0, 0, 500.0)))


def test_plot_and_simulate_with_an_object(tmp_path, capsys):
    pytest.importorskip("mujoco")
    out = tmp_path / "mug.png"
    assert main(["plot", "maeda2012", "--q1", "0", "--q2", "35", "--object", "mug", "--kind", "hand",
                 "--out", str(out), "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert out.stat().st_size > 0 and j["placement"]["clearance"] > 0
    sim = tmp_path / "sim"
    assert main(["simulate", "maeda2012", "--q1", "0", "--q2", "35", "--object", "can", "--out",
                 str(sim), "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["caged"] is True and (sim / "model.xml").is_file()
    assert "object_0" in (sim / "model.xml").read_text()
    assert main(["simulate", "maeda2012", "--q1", "0", "--q2", "35", "--object", "can",
                 "--radius", "40"]) == 2


def _cylinder_samples(radius, height, step):
    """Points of a z-axis cylinder's volume and of its surface (object frame, mm)."""
    vol = _grid_in_box((radius, radius, height / 2), step)
    vol = vol[np.hypot(vol[:, 0], vol[:, 1]) <= radius]
    t = np.linspace(0, 2 * np.pi, 180, endpoint=False)
    z = np.linspace(-height / 2, height / 2, 41)
    side = np.stack([np.repeat(radius * np.cos(t)[None], len(z), 0),
                     np.repeat(radius * np.sin(t)[None], len(z), 0),
                     np.repeat(z[:, None], len(t), 1)], -1).reshape(-1, 3)
    caps = vol[np.isclose(np.abs(vol[:, 2]), height / 2)]
    return vol, np.concatenate([side, caps])


def test_sweep_over_objects(tmp_path, capsys):
    """``sweep --object``: the can's row is at its inscribed radius (40 mm, by hand: min(R, H/2)
    of cylinder:42,80) and feasible only with a placement, which sampling of the can's volume
    confirms at the row's pose; the box's sphere holds but its corners hit (placement_limiting
    names the part); a resume with another object list is refused (exit 2) and leaves the file."""
    out = tmp_path / "objects.csv"
    argv = ["sweep", "maeda2012", "--object", "can", "--object", "box", "--out", str(out), "--json"]
    assert main(argv) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["written"] == 2 and [o["name"] for o in s["provenance"]["objects"]] == ["can", "box"]
    from cagegrasp.studies.sweep import read_rows
    rows = {r["object"]: r for r in read_rows(out)}
    can, box = rows["can"], rows["box"]
    assert float(can["r_min"]) == float(can["r_max"]) == 40.0
    assert float(box["r_min"]) == 44.0                       # box:100,90,88: half its least edge
    assert can["feasible"] == "true" and float(can["placement_clearance"]) > 0
    q1, q2, foam = (float(can[k]) for k in ("q1", "q2", "foam"))
    res = check_pose(DESIGN, q1, q2, radius=40.0, foam=foam)
    assert res.margin > 0
    obj = load_object("can")
    pl = search_placement(DESIGN, obj, inscribed_sphere(obj), q1, q2, foam)
    assert pl.clearance == pytest.approx(float(can["placement_clearance"]), abs=1e-6)
    vol, surf = _cylinder_samples(42.0, 80.0, 4.0)
    T = pl.T_hand_object
    to_h = lambda p: p @ T[:3, :3].T + T[:3, 3]              # noqa: E731
    parts = rigid_parts(DESIGN, q1, q2, foam)
    assert not any(_inside_part(p, to_h(vol)).any() for p in parts)
    nearest = min(_distance_to_part(p, to_h(surf)).min() for p in parts)
    assert nearest >= pl.fit_clearance - 1e-6               # samples lie on the surface
    assert nearest <= pl.fit_clearance + 1.5                # the side's sample spacing ~1.5 mm
    assert box["feasible"] == "false" and float(box["margin"]) > 0
    assert box["placement_clearance"] == "" and "hits" in box["placement_limiting"]
    before = out.read_bytes()
    assert main(["sweep", "maeda2012", "--object", "can", "--out", str(out)]) == 2
    assert "objects" in capsys.readouterr().err
    assert out.read_bytes() == before
    assert main(["sweep", "maeda2012", "--object", "can", "--radius", "40", "--out",
                 str(tmp_path / "x.csv")]) == 2


def test_codesign_with_objects(tmp_path, capsys):
    """``codesign --objects`` with objects: each contributes its certain inscribed radius (40 mm
    for sphere:40, by hand) and is placed at its range's pose on the co-designed hand; a ball's
    clearance is, independently, the distance from its centre to the nearest rigid part minus
    its radius. The can has no placement there (exit 1, naming the part); a bad spec is exit 2."""
    base = ["codesign", "--base", "maeda2012", "--bounds", "design/codesign-example.toml",
            "--starts", "4", "--json"]
    assert main(base + ["--objects", "sphere:40", "--objects", "dumbbell", "--out",
                        str(tmp_path / "cd")]) == 0
    d = json.loads(capsys.readouterr().out)
    stored = json.loads((tmp_path / "cd" / "result.json").read_text())
    assert stored["ranges"][1]["placement"] == d["ranges"][1]["placement"]
    r0, r1 = d["ranges"]
    dumbbell = inscribed_sphere(load_object("dumbbell")).best
    assert r0["r_min"] == r0["r_max"] == 40.0
    assert r1["r_min"] == pytest.approx(dumbbell.radius - dumbbell.bound, abs=1e-12)
    assert d["feasible"] and d["certified"] and r0["object"]["name"] == "sphere:40"
    from cagegrasp.design.hand import HandDesign
    hand = HandDesign.from_dict(d["design"])
    pl = r0["placement"]
    centre = np.asarray(pl["position"], float)[None]
    parts = rigid_parts(hand, r0["q1"], r0["q2"], d["foam"])
    gap = min(_distance_to_part(p, centre)[0] for p in parts) - 40.0
    assert pl["fit_clearance"] == pytest.approx(gap, abs=1e-3)   # coal's tolerance is 1e-4 mm
    assert pl["clearance"] <= pl["fit_clearance"] + 1e-9     # clearance: grasp pose and path
    assert r1["placement"]["clearance"] > 0
    assert main(base + ["--objects", "can", "--objects", "30"]) == 1
    d = json.loads(capsys.readouterr().out)
    assert not d["feasible"] and d["sphere_feasible"] and d["ranges"][0]["placement"] is None
    assert "can's" in d["ranges"][0]["placement_limiting"] and "can's" in d["limiting"]
    assert main(base + ["--objects", "box:1"]) == 2
    assert "--objects" in capsys.readouterr().err


def test_mujoco_grasp_with_the_real_shape(capsys):
    """The grasp test with the real shape: a sphere object agrees with the ball's own grasp test
    (a second model builder: the ball of cagegrasp.sim.mjcf) at 40 mm (grasped: the soft condition
    holds at (0, 35)) and at 25 mm (caged, not grasped: below the soft reach, the sphere
    conditions fail); the can, closed from the open pose around its placement, is grasped with
    the pose reached and the soft parts touching, from the command line (exit 0)."""
    pytest.importorskip("mujoco")
    from cagegrasp.sim.simulation import grasp_test
    from cagegrasp.sim.simulation_objects import object_grasp_test
    pose = (0.0, 35.0)
    for r, expect in ((40.0, "grasped"), (25.0, "caged, not grasped")):
        assert check_pose(DESIGN, *pose, radius=r).holds == (expect == "grasped")
        obj = load_object(f"sphere:{r:g}")
        pl = search_placement(DESIGN, obj, inscribed_sphere(obj), *pose)
        g = object_grasp_test(DESIGN, *pose, obj, pl.T_hand_object)
        assert g.status == grasp_test(DESIGN, *pose, r).status == expect
    assert main(["simulate", "maeda2012", "--q1", "0", "--q2", "35", "--object", "can",
                 "--test", "grasp", "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["grasped"] and j["grasp"]["status"] == "grasped" and "caging" not in j
    assert j["grasp"]["touching_at_rest"] and j["grasp"]["pose_error"] < 1.0
