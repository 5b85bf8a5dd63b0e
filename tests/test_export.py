"""export-urdf: the file loads back in Pinocchio with the frames of the model it came from."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from cagegrasp.cli import main
from cagegrasp.design.hand import load_design
from cagegrasp.kinematics.hand_model import hand_model
from cagegrasp.studies.export import export_urdf

DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def design():
    return load_design("maeda2012")


def test_frames_match_the_source_model(design, tmp_path):
    q1, q2 = -10.0, 20.0
    res = export_urdf(design, tmp_path / "hand.urdf", q1=q1, q2=q2, foam=20.0)
    model = pin.buildModelFromUrdf(str(res.urdf))
    pin.loadReferenceConfigurations(model, str(res.srdf), False)
    q = np.array(model.referenceConfigurations["grasp"])
    src = hand_model(design)
    q_src = src.configuration(q1 * DEG, q2 * DEG)
    assert model.nq == src.model.nq == 6 and np.allclose(q, q_src, atol=1e-15)
    data, sdata = model.createData(), src.model.createData()
    pin.framesForwardKinematics(model, data, q)
    pin.framesForwardKinematics(src.model, sdata, q_src)
    assert [f.name for f in model.frames] == [f.name for f in src.model.frames]
    for k, frame in enumerate(model.frames):
        assert data.oMf[k].isApprox(sdata.oMf[src.model.getFrameId(frame.name)], 1e-12), frame.name
    # independently (docs/geometry.md section 1): the fingertip of finger i, in mm
    b1, b2 = q1 * DEG, (q1 + q2) * DEG
    l0, l1, l2 = design.link_lengths
    r = design.finger_base_radius - l1 * math.sin(b1) - l2 * math.sin(b2)
    z = l0 + l1 * math.cos(b1) + l2 * math.cos(b2)
    for i in range(3):
        phi = 2 * math.pi * i / 3
        tip = data.oMf[model.getFrameId(f"f{i}_fingertip")].translation * 1000.0
        assert tip == pytest.approx([r * math.cos(phi), r * math.sin(phi), z], abs=1e-9)
    # joint limits from the design (rad)
    assert model.lowerPositionLimit == pytest.approx([design.q1_limits[0] * DEG, design.q2_limits[0] * DEG] * 3)
    assert model.upperPositionLimit == pytest.approx([design.q1_limits[1] * DEG, design.q2_limits[1] * DEG] * 3)


def test_geometry_boxes_knuckles_soft(design, tmp_path):
    res = export_urdf(design, tmp_path / "hand.urdf", foam=20.0)
    assert res.srdf is None and not (tmp_path / "hand.srdf").exists()
    root = ET.parse(res.urdf).getroot()
    for kind in ("visual", "collision"):
        names = [e.get("name") for e in root.iter(kind)]
        for i in range(3):
            for k in range(3):
                assert f"f{i}_link{k}" in names and f"f{i}_link{k}_soft" in names
            assert f"f{i}_knuckle1" in names and f"f{i}_knuckle2" in names
    soft = [e for e in root.iter("collision") if e.get("name").endswith("_soft")]
    assert len(soft) == 9
    for e in soft:  # radius thickness/2 + foam = 18 + 20 mm
        assert float(e.find("geometry/cylinder").get("radius")) == pytest.approx(0.038, abs=1e-15)
    box = next(e for e in root.iter("collision") if e.get("name") == "f0_link1")
    assert [float(v) for v in box.find("geometry/box").get("size").split()] == pytest.approx([0.036, 0.036, 0.045])
    geom = pin.buildGeomFromUrdf(pin.buildModelFromUrdf(str(res.urdf)), str(res.urdf),
                                 pin.GeometryType.COLLISION)
    assert geom.ngeoms == 1 + 3 * (3 + 3 + 2)  # palm; per finger 3 boxes, 3 soft, 2 knuckles
    assert "no pose given" in res.urdf.read_text().splitlines()[1]


def test_cli_export(tmp_path, capsys):
    out = tmp_path / "h.urdf"
    code = main(["export-urdf", "maeda2012", "--q1", "0", "--q2", "30", "--out", str(out), "--json"])
    payload = json.loads(capsys.readouterr().out)
    assert code == 0 and payload["pose"] == [0.0, 30.0] and payload["srdf"] == str(tmp_path / "h.srdf")
    assert "q1 = 0 deg, q2 = 30 deg" in out.read_text().splitlines()[1]
    for argv, field in ((["--q1", "0"], "--q1/--q2"), (["--q1", "90", "--q2", "0"], "q1"),
                        (["--foam", "99"], "foam")):
        code = main(["export-urdf", "maeda2012", *argv, "--out", str(out)])
        assert code == 2 and field in capsys.readouterr().err
    code = main(["export-urdf", "maeda2012", "--out", str(tmp_path / "h.xml")])
    assert code == 2 and "--out" in capsys.readouterr().err


def _colliding(model, geom, q) -> set[tuple[str, str]]:
    """The link pairs whose collision geometries intersect at ``q`` (coal, through Pinocchio)."""
    data, gdata = model.createData(), pin.GeometryData(geom)
    pin.computeCollisions(model, data, geom, gdata, q, False)
    link = lambda k: model.frames[geom.geometryObjects[k].parentFrame].name  # noqa: E731
    return {tuple(sorted((link(p.first), link(p.second)))) for k, p in enumerate(geom.collisionPairs)
            if gdata.collisionResults[k].isCollision()}


def test_srdf_disables_exactly_the_pairs_that_always_touch(design, tmp_path):
    """Pinocchio's collision model of the exported URDF (every pair of geometries of
    different joints) reports self-collisions at every pose: the knuckles and soft parts
    overlap the neighbouring links. Those pairs are the SRDF's disabled ones: each one
    with geometry on both sides collides at every pose tried; with them removed, open
    poses report nothing, and at a closed pose (q1 = q2 = 20 deg, where the distal foams
    of adjacent fingers meet) the checker still reports those real contacts, and only
    them (pairs of different fingers)."""
    res = export_urdf(design, tmp_path / "hand.urdf", q1=0.0, q2=30.0)
    disabled = {tuple(sorted((e.get("link1"), e.get("link2"))))
                for e in ET.parse(res.srdf).getroot().iter("disable_collisions")}
    assert ("f0_link0", "palm") in disabled and ("f1_link1", "f1_link2") in disabled
    model = pin.buildModelFromUrdf(str(res.urdf))
    geom = pin.buildGeomFromUrdf(model, str(res.urdf), pin.GeometryType.COLLISION)
    geom.addAllCollisionPairs()
    kept = geom.copy()
    pin.removeCollisionPairs(model, kept, str(res.srdf))
    assert 0 < len(kept.collisionPairs) < len(geom.collisionPairs)
    src = hand_model(design)
    movable = {p for p in disabled if "palm" not in p and not any("fingertip" in n for n in p)}
    for q1, q2 in ((0.0, 30.0), (-20.0, 0.0), (10.0, 20.0), (-10.0, 50.0), (20.0, 20.0)):
        q = src.configuration(q1 * DEG, q2 * DEG)
        assert movable <= _colliding(model, geom, q), (q1, q2)  # they always touch
        left = _colliding(model, kept, q)
        if (q1, q2) == (20.0, 20.0):
            assert left == {("f0_link2", "f1_link2"), ("f0_link2", "f2_link2"), ("f1_link2", "f2_link2")}
        else:
            assert left == set(), (q1, q2)
    pin.loadReferenceConfigurations(model, str(res.srdf), False)
    assert _colliding(model, kept, model.referenceConfigurations["grasp"]) == set()
